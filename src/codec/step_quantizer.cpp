#include "tamr/codec/step_quantizer.hpp"

#include <algorithm>
#include <cmath>

#include "tamr/core/error.hpp"

namespace tamr {

float factor_step(std::uint8_t exponent) { return std::exp2(-float(exponent) / 4.f); }

namespace {

std::int32_t code_of(double x, double inverse_step, double deadzone) {
    const double m = std::floor(std::fabs(x) * inverse_step - deadzone + 0.5);
    if (m <= 0) return 0;
    if (m > double(kMaxCoefficientCode))
        throw InvalidArgument("quantization step too fine: a coefficient needs a code above 2^30");
    return static_cast<std::int32_t>(x < 0 ? -m : m);
}

}  // namespace

QuantizedTucker quantize_with_step(const TuckerModel<float>& model, const StepQuantization& s) {
    if (!(s.step > 0) || !std::isfinite(s.step) || !(s.factor_scale > 0) || !(s.deadzone >= 0 && s.deadzone < 0.5))
        throw InvalidArgument("quantization step " + std::to_string(s.step) + ": need a finite step > 0");
    const Shape full = model.core.shape();
    if (full.order() != 3) throw InvalidArgument("step quantization needs an order-3 model");
    const bool factors = !model.factors.empty();
    const double inverse = 1.0 / s.step;
    // Core codes at full rank, then the ranks: the last slice per mode that holds a non-zero.
    std::vector<std::int32_t> codes(model.core.numel());
    std::array<std::size_t, 3> last{0, 0, 0};
    bool any = false;
    const float* b = model.core.data();
    for (std::size_t k = 0, at = 0; k < full[2]; ++k)
        for (std::size_t j = 0; j < full[1]; ++j)
            for (std::size_t i = 0; i < full[0]; ++i, ++at) {
                codes[at] = code_of(b[at], inverse, s.deadzone);
                if (codes[at] == 0) continue;
                any = true;
                last[0] = std::max(last[0], i), last[1] = std::max(last[1], j), last[2] = std::max(last[2], k);
            }
    QuantizedTucker q;
    if (!any) return q;
    for (std::size_t n = 0; n < 3; ++n) {
        q.ranks[n] = static_cast<std::uint32_t>(last[n] + 1);
        if (factors) q.dims[n] = static_cast<std::uint32_t>(model.factors[n].dim(0));
    }
    q.allocate();
    const auto& r = q.ranks;
    std::array<std::vector<double>, 3> slice_energy;
    for (std::size_t n = 0; n < 3; ++n) slice_energy[n].assign(r[n], 0.0);
    for (std::size_t k = 0; k < r[2]; ++k)
        for (std::size_t j = 0; j < r[1]; ++j)
            for (std::size_t i = 0; i < r[0]; ++i) {
                const std::int32_t c = codes[i + full[0] * (j + full[1] * k)];
                q.core[i + r[0] * (j + std::size_t(r[1]) * k)] = c;
                const double e = double(c) * double(c) * s.step * s.step;
                slice_energy[0][i] += e, slice_energy[1][j] += e, slice_energy[2][k] += e;
            }
    if (!factors) return q;
    for (std::size_t n = 0; n < 3; ++n) {
        const Tensor<float>& u = model.factors[n];
        for (std::size_t c = 0; c < r[n]; ++c) {
            // Step s·scale/‖B_c‖ as 2^(-e/4), e in [0, 255]; a column whose slice is all zero
            // contributes nothing and takes the coarsest step.
            const double norm = std::sqrt(slice_energy[n][c]);
            double e = norm > 0 ? std::round(-4.0 * std::log2(s.factor_scale * s.step / norm)) : 0.0;
            e = std::clamp(e, 0.0, 255.0);
            q.factor_exponents[n][c] = static_cast<std::uint8_t>(e);
            const double inverse_step = 1.0 / double(factor_step(q.factor_exponents[n][c]));
            for (std::size_t row = 0; row < q.dims[n]; ++row)
                q.factors[n][row + std::size_t(q.dims[n]) * c] = code_of(u(row, c), inverse_step, 0.0);
        }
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

}  // namespace tamr
