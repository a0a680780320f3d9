#include "tamr/codec/step_quantizer.hpp"

#include <algorithm>
#include <cmath>

#include "tamr/core/error.hpp"

namespace tamr {

StepQuantization for_samples(StepQuantization s, DType type) {
    if (!dtype_is_float(type) && s.step < 1) s.rdo = 0;
    return s;
}

float factor_step(std::uint8_t exponent) {
    // 2^(-e/4) from the four correctly rounded quarter-octave mantissas and an exact power of
    // two, not libm's exp2f: the same floats on every platform, which the error-bounded mode's
    // base needs (docs/decisions.md, "Residuals for a point-wise error bound"). Equal to glibc's
    // exp2f for every e a payload may hold (StepQuantizer.FactorStepsAreTheCorrectlyRoundedPowers).
    static constexpr float kQuarterOctaves[4] = {0x1p+0f, 0x1.ae89fap-1f, 0x1.6a09e6p-1f, 0x1.306fe0p-1f};
    return std::ldexp(kQuarterOctaves[exponent % 4], -int(exponent / 4));
}

namespace {

std::int32_t code_of(double x, double inverse_step, double deadzone) {
    const double m = std::floor(std::fabs(x) * inverse_step - deadzone + 0.5);
    if (m <= 0) return 0;
    if (!(m <= double(kMaxCoefficientCode)))  // also NaN
        throw InvalidArgument("quantization step too fine: a coefficient needs a code above 2^30");
    return static_cast<std::int32_t>(x < 0 ? -m : m);
}

}  // namespace

namespace {

// About the bits the range coder spends on a code (docs/decisions.md, "Ranks by rate and
// distortion"): a zero next to zeros is nearly free, a magnitude m costs its exponent in unary,
// one adaptive and log2(m) - 1 plain mantissa bits and a sign.
double code_bits(std::int32_t c) {
    if (c == 0) return 0.1;
    const double m = std::fabs(double(c));
    return 3.0 + 2.0 * std::log2(m);
}

}  // namespace

void check_step_quantization(const StepQuantization& s) {
    if (!(s.step > 0) || !std::isfinite(s.step)) throw InvalidArgument("quantization step " + std::to_string(s.step) + ": need a finite step > 0");
    if (!(s.factor_scale > 0) || !std::isfinite(s.factor_scale))
        throw InvalidArgument("factor scale " + std::to_string(s.factor_scale) + ": need a finite scale > 0");
    if (!(s.deadzone >= 0 && s.deadzone < 0.5)) throw InvalidArgument("dead zone " + std::to_string(s.deadzone) + ": need [0, 0.5)");
    if (!(s.rdo >= 0 && std::isfinite(s.rdo)))
        throw InvalidArgument("rate–distortion weight (rdo) " + std::to_string(s.rdo) + ": need a finite weight >= 0");
}

QuantizedTucker quantize_with_step(const TuckerModel<float>& model, const StepQuantization& s) {
    check_step_quantization(s);
    const Shape full = model.core.shape();
    if (full.order() != 3) throw InvalidArgument("step quantization needs an order-3 model");
    const bool has_factors = !model.factors.empty();
    const double inverse = 1.0 / s.step;
    const std::array<std::size_t, 3> f{full[0], full[1], full[2]};
    const auto at = [&](std::size_t i, std::size_t j, std::size_t k) { return i + f[0] * (j + f[1] * k); };
    // Core codes at full rank and the energy each slice keeps.
    std::vector<std::int32_t> codes(model.core.numel());
    std::array<std::vector<double>, 3> energy{std::vector<double>(f[0]), std::vector<double>(f[1]), std::vector<double>(f[2])};
    std::array<std::size_t, 3> r{0, 0, 0};
    const float* b = model.core.data();
    for (std::size_t k = 0; k < f[2]; ++k)
        for (std::size_t j = 0; j < f[1]; ++j)
            for (std::size_t i = 0; i < f[0]; ++i) {
                const std::int32_t c = codes[at(i, j, k)] = code_of(b[at(i, j, k)], inverse, s.deadzone);
                if (c == 0) continue;
                const double e = double(c) * double(c) * s.step * s.step;
                energy[0][i] += e, energy[1][j] += e, energy[2][k] += e;
                r[0] = std::max(r[0], i + 1), r[1] = std::max(r[1], j + 1), r[2] = std::max(r[2], k + 1);
            }
    QuantizedTucker q;
    if (r[0] == 0) return q;
    // Factor columns at step scale·step/‖B_c‖ as 2^(-e/4), e in [0, 255] (a column whose slice
    // is all zero takes the coarsest step), coded at full rank first so their cost is known.
    std::array<std::vector<std::uint8_t>, 3> exponents;
    std::array<std::vector<std::int32_t>, 3> columns;
    for (std::size_t n = 0; n < 3 && has_factors; ++n) {
        const Tensor<float>& u = model.factors[n];
        const std::size_t rows = u.dim(0);
        exponents[n].resize(r[n]);
        columns[n].resize(rows * r[n]);
        for (std::size_t c = 0; c < r[n]; ++c) {
            const double norm = std::sqrt(energy[n][c]);
            const double e = norm > 0 ? std::round(-4.0 * std::log2(s.factor_scale * s.step / norm)) : 0.0;
            // |u| <= 1 with a step of 2^(-e/4) needs codes up to 2^(e/4): e <= 116 keeps them
            // below 2^29, whatever the step (finer would only spend bits on rounding noise).
            exponents[n][c] = static_cast<std::uint8_t>(std::clamp(e, 0.0, 116.0));
            const double inverse_step = 1.0 / double(factor_step(exponents[n][c]));
            for (std::size_t row = 0; row < rows; ++row) columns[n][row + rows * c] = code_of(u(row, c), inverse_step, 0.0);
        }
    }
    // Calls f(code) for every code of mode n's last slice inside the ranks r.
    const auto for_last_slice = [&](std::size_t n, auto&& f) {
        std::array<std::size_t, 3> lo{0, 0, 0};
        lo[n] = r[n] - 1;
        for (std::size_t k = lo[2]; k < r[2]; ++k)
            for (std::size_t j = lo[1]; j < r[1]; ++j)
                for (std::size_t i = lo[0]; i < r[0]; ++i) f(codes[at(i, j, k)]);
    };
    // Ranks by rate and distortion: drop a mode's last slice while what it removes from the
    // error is worth less than its bits at the slope of uniform quantization, dD/dR =
    // (ln 2 / 6) step² per bit. Slices can only go from the end (ranks stay prefixes).
    const double lambda = std::log(2.0) / 6.0 * s.step * s.step;
    for (bool dropped = true; dropped;) {
        dropped = false;
        for (std::size_t n = 0; n < 3; ++n) {
            while (r[n] > 1) {
                const std::size_t last = r[n] - 1;
                double kept = 0, bits = 0;
                for_last_slice(n, [&](std::int32_t c) {
                    bits += code_bits(c);
                    kept += double(c) * double(c);
                });
                kept *= s.step * s.step;
                if (has_factors) {
                    const std::size_t rows = model.factors[n].dim(0);
                    for (std::size_t row = 0; row < rows; ++row) bits += code_bits(columns[n][row + rows * last]);
                }
                if (kept >= lambda * bits) break;
                --r[n];
                dropped = true;
            }
        }
    }
    // Rate–distortion optimized codes (optimize_core_codes) inside the ranks kept, then the
    // trailing slices that were left all zero go too (their factor columns cost bits).
    if (s.rdo > 0) {
        QuantizedTucker box;
        box.ranks = {std::uint32_t(r[0]), std::uint32_t(r[1]), std::uint32_t(r[2])};
        box.core.resize(box.core_size());
        std::vector<double> scaled(box.core.size());
        for (std::size_t k = 0; k < r[2]; ++k)
            for (std::size_t j = 0; j < r[1]; ++j)
                for (std::size_t i = 0; i < r[0]; ++i) {
                    const std::size_t in_box = i + r[0] * (j + r[1] * k);
                    box.core[in_box] = codes[at(i, j, k)];
                    scaled[in_box] = double(b[at(i, j, k)]) * inverse;
                }
        optimize_core_codes(box, scaled, s.rdo * std::log(2.0) / 6.0);
        for (std::size_t k = 0; k < r[2]; ++k)
            for (std::size_t j = 0; j < r[1]; ++j)
                for (std::size_t i = 0; i < r[0]; ++i) codes[at(i, j, k)] = box.core[i + r[0] * (j + r[1] * k)];
        const auto last_slice_is_zero = [&](std::size_t n) {
            bool zero = true;
            for_last_slice(n, [&](std::int32_t c) { zero = zero && c == 0; });
            return zero;
        };
        for (bool dropped = true; dropped;) {
            dropped = false;
            for (std::size_t n = 0; n < 3; ++n)
                while (r[n] > 1 && last_slice_is_zero(n)) --r[n], dropped = true;
        }
    }
    bool any_left = false;
    for (std::size_t k = 0; k < r[2] && !any_left; ++k)
        for (std::size_t j = 0; j < r[1] && !any_left; ++j)
            for (std::size_t i = 0; i < r[0] && !any_left; ++i) any_left = codes[at(i, j, k)] != 0;
    if (!any_left) return q;  // truncation left only zeros: the brick is its mean
    for (std::size_t n = 0; n < 3; ++n) {
        q.ranks[n] = static_cast<std::uint32_t>(r[n]);
        if (has_factors) q.dims[n] = static_cast<std::uint32_t>(model.factors[n].dim(0));
    }
    q.allocate();
    for (std::size_t k = 0; k < r[2]; ++k)
        for (std::size_t j = 0; j < r[1]; ++j)
            for (std::size_t i = 0; i < r[0]; ++i) q.core[i + r[0] * (j + r[1] * k)] = codes[at(i, j, k)];
    for (std::size_t n = 0; n < 3 && has_factors; ++n) {
        const std::size_t rows = q.dims[n];
        std::copy_n(exponents[n].begin(), r[n], q.factor_exponents[n].begin());
        std::copy_n(columns[n].begin(), rows * r[n], q.factors[n].begin());
    }
    return q;
}

TuckerModel<float> dequantize(const QuantizedTucker& q, float step) {
    TuckerModel<float> m;
    const auto& r = q.ranks;
    m.core = Tensor<float>(Shape{r[0], r[1], r[2]}, uninitialized);
    for (std::size_t i = 0; i < q.core.size(); ++i) m.core.data()[i] = float(q.core[i]) * step;
    if (q.has_factors())
        for (std::size_t n = 0; n < 3; ++n) {
            m.factors.emplace_back(Shape{q.dims[n], r[n]}, uninitialized);
            float* out = m.factors.back().data();
            for (std::size_t c = 0; c < r[n]; ++c) {
                const float delta = factor_step(q.factor_exponents[n][c]);
                for (std::size_t row = 0; row < q.dims[n]; ++row) {
                    const std::size_t at = row + std::size_t(q.dims[n]) * c;
                    out[at] = float(q.factors[n][at]) * delta;
                }
            }
        }
    return m;
}

double coded_level_step(double step, double coarse_cap, double growth, std::size_t level) {
    const double plain = step * std::pow(growth, double(level));
    return level > 0 && coarse_cap > 0 ? std::min(plain, coarse_cap * growth) : plain;
}

}  // namespace tamr
