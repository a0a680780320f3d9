#include "tamr/codec/log_quantizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace tamr {

LogQuantizer LogQuantizer::fit(std::span<const float> values, unsigned bits, float delta) {
    LogQuantizer q;
    q.bits = bits;
    q.delta = delta;
    for (float v : values) q.max_abs = std::max(q.max_abs, std::abs(v));
    return q;
}

std::uint32_t LogQuantizer::quantize(float x) const {
    const double a = std::abs(double(x));
    const double top = std::log2(1.0 + double(max_abs) / double(delta));
    std::uint32_t magnitude = 0;
    if (top > 0 && a > 0) {
        const double t = std::log2(1.0 + a / double(delta)) / top * magnitude_levels();
        magnitude = static_cast<std::uint32_t>(std::clamp(std::nearbyint(t), 0.0, double(magnitude_levels())));
    }
    // A zero magnitude is coded without sign, so +0 and -0 decode alike.
    return magnitude == 0 ? 0 : (std::signbit(x) ? sign_bit() : 0) | magnitude;
}

float LogQuantizer::dequantize(std::uint32_t code) const {
    const std::uint32_t magnitude = code & (sign_bit() - 1);
    if (magnitude == 0) return 0.f;
    const double top = std::log2(1.0 + double(max_abs) / double(delta));
    const double a = double(delta) * (std::exp2(top * magnitude / magnitude_levels()) - 1.0);
    return static_cast<float>((code & sign_bit()) ? -a : a);
}

double LogQuantizer::log_bound() const {
    const double top = std::log2(1.0 + double(max_abs) / double(delta));
    return magnitude_levels() ? 0.5 * top / magnitude_levels() : 0.0;
}

double squared_error(const LogQuantizer& q, std::span<const float> values) {
    double sum = 0;
    for (float v : values) {
        const double d = double(v) - double(q.dequantize(q.quantize(v)));
        sum += d * d;
    }
    return sum;
}

LogQuantizer LogQuantizer::fit_best_delta(std::span<const float> values, unsigned bits) {
    LogQuantizer best = fit(values, bits, 1.0f);
    if (best.max_abs == 0) return best;
    // The search runs on at most 4096 evenly strided values (the cores of large bricks have
    // 32^3); |x|max is always that of all values.
    std::vector<float> sample;
    std::span<const float> probe = values;
    if (values.size() > 4096) {
        const std::size_t stride = values.size() / 4096;
        for (std::size_t i = 0; i < values.size(); i += stride) sample.push_back(values[i]);
        probe = sample;
    }
    double best_error = squared_error(best, probe);
    // delta from |x|max (nearly linear: log2(1 + t) ~ t for t << 1 is linear, so a delta far
    // above |x|max approaches linear quantization) down to |x|max / 2^40 (strongly logarithmic).
    for (int k = -6; k <= 40; ++k) {
        const float delta = static_cast<float>(std::ldexp(double(best.max_abs), -k));
        if (!(delta > std::numeric_limits<float>::min())) break;
        LogQuantizer candidate = best;
        candidate.delta = delta;
        const double e = squared_error(candidate, probe);
        if (e < best_error) {
            best_error = e;
            best = candidate;
        }
    }
    return best;
}

}  // namespace tamr
