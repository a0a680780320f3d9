#pragma once
// The quantization settings of a Tucker model, named as in the thesis's Fig. 5.2/5.3:
// "U:16lin B:8log+" = factor matrices linear at 16 bits (Eq. 5.1), core logarithmic at 8 bits
// (Eq. 5.2) with the hot corner B(0,0,0) kept as float32 ('+'). "U:32 B:32" is the float
// reference. tamr adds "B:8logs": the scale-aware log2(1 + |x|/delta) with delta per brick.

#include <string>
#include <string_view>

namespace tamr {

enum class CoreQuantization : unsigned char {
    float32 = 0,     ///< "B:32"
    linear = 1,      ///< "B:8lin": Eq. 5.1 over the core's own min/max
    log = 2,         ///< "B:8log": Eq. 5.2, sign + magnitude bits
    log_scaled = 3,  ///< "B:8logs": log2(1 + |x|/delta) / log2(1 + |x|max/delta), delta per brick
    coded = 4,       ///< "coded": one uniform step for all bricks, entropy coded (StepQuantization)
};

struct QuantizationScheme {
    /// Bits per factor-matrix coefficient: 8 or 16 (linear, Eq. 5.1) or 32 (float).
    unsigned factor_bits = 16;
    /// Bits per core coefficient: 8, 12 or 16 when quantized (log: one of them is the sign), 32 float.
    unsigned core_bits = 8;
    CoreQuantization core = CoreQuantization::log;
    /// Keep B(0,0,0) as float32 and quantize the others over their own range (Sec. 5.2.1).
    bool hot_corner = true;

    /// The canonical name, e.g. "U:16lin B:8log+" (parse_quantization_scheme(name()) == *this).
    std::string name() const;
    friend bool operator==(const QuantizationScheme&, const QuantizationScheme&) = default;
};

/// The scheme of coded (rate–distortion) containers; name() "coded".
inline QuantizationScheme coded_quantization_scheme() { return {32, 32, CoreQuantization::coded, false}; }

/// Parses "U:<8|16>lin B:<8|12|16><lin|log|logs>[+]" or "U:32" / "B:32" parts, in either order,
/// separated by spaces (a missing part keeps the default: U:16lin, B:8log+). Throws
/// InvalidArgument naming what is accepted.
QuantizationScheme parse_quantization_scheme(std::string_view text);

/// The thesis's best setting, U:16lin B:8log+ (Sec. 5.2.3).
inline QuantizationScheme thesis_quantization_scheme() { return {}; }

/// tamr's default, U:16lin B:8logs+: the thesis's setting with the per-brick scale of the log
/// formula, which includes delta = 1 (Eq. 5.2) in its search and so never does worse; measured
/// +0.39 dB SNR on the 16-bit cranium CT, +0.01-0.02 dB on 8-bit scans
/// (docs/results/quantization.md).
inline QuantizationScheme default_quantization_scheme() {
    QuantizationScheme s;
    s.core = CoreQuantization::log_scaled;
    return s;
}

}  // namespace tamr
