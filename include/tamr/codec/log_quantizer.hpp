#pragma once
// Logarithmic quantization of core coefficients with a separate sign, Eq. 5.2:
// |x~| = (2^M - 1) log2(1 + |x|/delta) / log2(1 + |x|max/delta), M = bits - 1 magnitude bits,
// the sign in the top bit. delta = 1 is the thesis's formula; it depends on the data's units
// (nearly linear for values in [0, 1], strongly logarithmic for 16-bit CT), so tamr can choose
// delta per brick to minimize the squared error (the "logs" setting; docs/decisions.md).

#include <cstdint>
#include <span>

namespace tamr {

struct LogQuantizer {
    float max_abs = 0;  ///< |x|max over the quantized values
    float delta = 1;    ///< the scale: 1 for Eq. 5.2
    unsigned bits = 8;  ///< 2..16 including the sign bit

    /// Eq. 5.2 (delta = 1) over `values`.
    static LogQuantizer fit(std::span<const float> values, unsigned bits, float delta = 1.0f);
    /// The delta with the smallest squared error over (up to 512 of) `values` among 1 (Eq. 5.2)
    /// and |x|max * 2^-k, k = -6..40 (every second k, then the neighbours of the best).
    static LogQuantizer fit_best_delta(std::span<const float> values, unsigned bits);

    std::uint32_t magnitude_levels() const { return (std::uint32_t{1} << (bits - 1)) - 1; }
    std::uint32_t sign_bit() const { return std::uint32_t{1} << (bits - 1); }
    std::uint32_t quantize(float x) const;
    float dequantize(std::uint32_t code) const;
    /// quantize() of every value, the constants of Eq. 5.2 computed once.
    void quantize_all(std::span<const float> values, std::uint32_t* codes) const;
    /// Relative bound in the log domain: for |x| <= max_abs, the decoded magnitude y satisfies
    /// 2^-h <= (1 + |y|/delta) / (1 + |x|/delta) <= 2^h with h = log_bound().
    double log_bound() const;
};

/// Sum of squared errors of coding `values` with `q` (for choosing settings).
double squared_error(const LogQuantizer& q, std::span<const float> values);

}  // namespace tamr
