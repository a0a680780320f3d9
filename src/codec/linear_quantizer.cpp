#include "tamr/codec/linear_quantizer.hpp"

#include <algorithm>
#include <cmath>

namespace tamr {

LinearQuantizer LinearQuantizer::fit(std::span<const float> values, unsigned bits) {
    LinearQuantizer q;
    q.bits = bits;
    if (values.empty()) return q;
    const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
    q.min = *lo;
    q.max = *hi;
    return q;
}

std::uint32_t LinearQuantizer::quantize(float x) const {
    const double width = double(max) - double(min);
    if (!(width > 0)) return 0;
    const double t = (double(x) - double(min)) / width * levels();
    return static_cast<std::uint32_t>(std::clamp(std::nearbyint(t), 0.0, double(levels())));
}

}  // namespace tamr
