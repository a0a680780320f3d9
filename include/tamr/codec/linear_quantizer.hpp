#pragma once
// Linear quantization, Eq. 5.1: x~ = round((2^Q - 1) (x - min) / (max - min)). Used for the
// factor matrices (one min/max pair for all matrices of a decomposition, Sec. 5.2.1) and, for
// comparison, for the core.

#include <cstdint>
#include <span>

namespace tamr {

struct LinearQuantizer {
    float min = 0;
    float max = 0;
    unsigned bits = 16;  ///< 1..16

    /// The range of `values` at `bits` (an empty or constant input gives a zero-width range,
    /// which codes every value as 0 and decodes it exactly).
    static LinearQuantizer fit(std::span<const float> values, unsigned bits);

    std::uint32_t levels() const { return (std::uint32_t{1} << bits) - 1; }
    /// The distance between neighbouring codes; the error of a value in range is at most step()/2.
    double step() const { return levels() ? (double(max) - double(min)) / levels() : 0.0; }
    std::uint32_t quantize(float x) const;
    float dequantize(std::uint32_t code) const {
        return static_cast<float>(double(min) + step() * double(code));
    }
};

}  // namespace tamr
