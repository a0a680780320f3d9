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

namespace {

// Eq. 5.2 with its constants computed once: code = round(levels * log2(1 + |x|/delta) / top).
struct PreparedLog {
    double inverse_delta, scale, top_per_level, delta;
    std::uint32_t levels, sign;
    explicit PreparedLog(const LogQuantizer& q)
        : inverse_delta(1.0 / double(q.delta)), delta(q.delta), levels(q.magnitude_levels()), sign(q.sign_bit()) {
        const double top = std::log2(1.0 + double(q.max_abs) / double(q.delta));
        scale = top > 0 ? double(levels) / top : 0.0;
        top_per_level = levels ? top / double(levels) : 0.0;
    }
    std::uint32_t quantize(float x) const {
        const double a = std::abs(double(x));
        if (scale == 0 || a == 0) return 0;
        const double t = std::log2(1.0 + a * inverse_delta) * scale;
        const auto magnitude = static_cast<std::uint32_t>(std::clamp(std::nearbyint(t), 0.0, double(levels)));
        // A zero magnitude is coded without sign, so +0 and -0 decode alike.
        return magnitude == 0 ? 0 : (std::signbit(x) ? sign : 0) | magnitude;
    }
    float dequantize(std::uint32_t code) const {
        const std::uint32_t magnitude = code & (sign - 1);
        if (magnitude == 0) return 0.f;
        const double a = delta * (std::exp2(top_per_level * magnitude) - 1.0);
        return static_cast<float>((code & sign) ? -a : a);
    }
};

}  // namespace

std::uint32_t LogQuantizer::quantize(float x) const { return PreparedLog(*this).quantize(x); }

float LogQuantizer::dequantize(std::uint32_t code) const { return PreparedLog(*this).dequantize(code); }

void LogQuantizer::quantize_all(std::span<const float> values, std::uint32_t* codes) const {
    const PreparedLog p(*this);
    for (std::size_t i = 0; i < values.size(); ++i) codes[i] = p.quantize(values[i]);
}

double LogQuantizer::log_bound() const {
    const double top = std::log2(1.0 + double(max_abs) / double(delta));
    return magnitude_levels() ? 0.5 * top / magnitude_levels() : 0.0;
}

double squared_error(const LogQuantizer& q, std::span<const float> values) {
    const PreparedLog p(q);
    // Up to 12 bits, decoding by table costs fewer exp2 than the values do.
    std::vector<float> table;
    if (q.bits <= 12 && values.size() > (std::size_t{1} << (q.bits - 1))) {
        table.resize(std::size_t{1} << q.bits);
        for (std::uint32_t c = 0; c < table.size(); ++c) table[c] = p.dequantize(c);
    }
    double sum = 0;
    for (float v : values) {
        const std::uint32_t code = p.quantize(v);
        const double d = double(v) - double(table.empty() ? p.dequantize(code) : table[code]);
        sum += d * d;
    }
    return sum;
}

LogQuantizer LogQuantizer::fit_best_delta(std::span<const float> values, unsigned bits) {
    LogQuantizer best = fit(values, bits, 1.0f);
    if (best.max_abs == 0) return best;
    // The search runs on at most 512 evenly strided values (a 32^3 brick's core has 4096,
    // model 2's 32768); |x|max is always that of all values.
    std::vector<float> sample;
    std::span<const float> probe = values;
    if (values.size() > 512) {
        const std::size_t stride = values.size() / 512;
        for (std::size_t i = 0; i < values.size(); i += stride) sample.push_back(values[i]);
        probe = sample;
    }
    double best_error = squared_error(best, probe);
    // delta = |x|max * 2^-k from k = -6 (delta far above |x|max: log2(1 + t) ~ t, nearly linear)
    // to k = 40 (strongly logarithmic): every second k, then the neighbours of the best.
    auto try_k = [&](int k) {
        const float delta = static_cast<float>(std::ldexp(double(best.max_abs), -k));
        if (!(delta > std::numeric_limits<float>::min())) return;
        LogQuantizer candidate = best;
        candidate.delta = delta;
        const double e = squared_error(candidate, probe);
        if (e < best_error) {
            best_error = e;
            best = candidate;
        }
    };
    for (int k = -6; k <= 40; k += 2) try_k(k);
    if (best.delta != 1.0f) {
        const int k = static_cast<int>(std::lround(std::log2(double(best.max_abs) / double(best.delta))));
        try_k(k - 1);
        try_k(k + 1);
    }
    // Chosen on a sample: kept only if it beats Eq. 5.2 on all values too, so the result is
    // never worse than delta = 1.
    if (!sample.empty() && best.delta != 1.0f) {
        const LogQuantizer plain = fit(values, bits, 1.0f);
        if (squared_error(best, values) > squared_error(plain, values)) return plain;
    }
    return best;
}

}  // namespace tamr
