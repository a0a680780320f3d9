#include "tamr/core/min_max.hpp"

#include <cmath>

namespace tamr {

std::pair<float, float> min_max(std::span<const float> values) {
    float lo = INFINITY, hi = -INFINITY;
    for (const float v : values) lo = v < lo ? v : lo, hi = hi < v ? v : hi;
    return {lo, hi};
}

}  // namespace tamr
