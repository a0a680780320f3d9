#pragma once
// The integer Tucker coefficients of one brick and their entropy coding (docs/format.md,
// "Coded brick payload"; docs/decisions.md, "Entropy coding"). Order: for every shell
// m = 0, 1, ... the column m of U_1, U_2, U_3, then the core entries whose largest index is m,
// so that rank K (the leading K columns and the leading K x K x K core block, Sec. 3.5) is a
// prefix of the stream and decodes without touching the rest.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace tamr {

/// Integer coefficients of a brick. Factor columns carry their own step 2^(-e/4) (their
/// precision follows how much the column contributes to the error); the core shares one step.
struct QuantizedTucker {
    std::array<std::uint32_t, 3> dims{};   ///< rows of each factor; all 0 when there are no factors (model 2)
    std::array<std::uint32_t, 3> ranks{};  ///< columns of each factor, dims of the core, each >= 1
    std::array<std::vector<std::int32_t>, 3> factors;          ///< dims[n] x ranks[n], column-major
    std::array<std::vector<std::uint8_t>, 3> factor_exponents;  ///< ranks[n] per mode
    std::vector<std::int32_t> core;                             ///< ranks[0] x ranks[1] x ranks[2], x fastest

    bool has_factors() const { return dims[0] != 0; }
    std::size_t core_size() const { return std::size_t(ranks[0]) * ranks[1] * ranks[2]; }
    /// Sizes every vector for dims and ranks, zero filled.
    void allocate();
};

/// Magnitudes the coder takes: |code| < 2^30.
inline constexpr std::int64_t kMaxCoefficientCode = (std::int64_t{1} << 30) - 1;

/// The coded stream of all shells. Asserts every code is within kMaxCoefficientCode.
std::vector<unsigned char> encode_coefficients(const QuantizedTucker& q);

/// Where the bits of q's stream go, from the coder's own adaptive probabilities (-log2 p per
/// decision, so the parts add up to the stream's size within its few flush bytes): the factor
/// columns' step exponents and predictor flags, their values, the core's zero codes and its
/// other codes; and how many numbers each holds.
struct CodedBits {
    double factor_steps = 0, factor_values = 0, core_zeros = 0, core_values = 0;
    std::uint64_t factor_numbers = 0, core_numbers = 0, core_zero_count = 0;
};
CodedBits coded_bits(const QuantizedTucker& q);

/// Columns of integer codes (column-major, `rows` each) with a step exponent each, coded as a
/// payload's factor columns are (docs/format.md, "Coded brick payload"): model 2's coded global
/// bases. Asserts every code is within kMaxCoefficientCode.
std::vector<unsigned char> encode_columns(std::span<const std::int32_t> codes, std::size_t rows,
                                          std::span<const std::uint8_t> exponents);
/// Decodes what encode_columns wrote for `columns` columns of `rows` rows. Throws FormatError
/// naming `what` when the stream is corrupt, truncated or longer.
void decode_columns(std::span<const unsigned char> bytes, std::size_t rows, std::size_t columns, std::vector<std::int32_t>& codes,
                    std::vector<std::uint8_t>& exponents, const std::string& what);

/// Rate–distortion optimized core codes: in coding order, each non-zero code may move one step
/// toward zero, or to zero, where that lowers (|y| - |code|)² + lambda · bits, the bits read
/// from the coder's own adaptive models at that point of the stream (the models then adapt to
/// the code chosen, as the encoder's will). `scaled` holds the core coefficients divided by the
/// step, in q.core's layout. Greedy: a choice's effect on later contexts is not weighed.
void optimize_core_codes(QuantizedTucker& q, std::span<const double> scaled, double lambda);

/// Decodes shells [0, shells) of a stream written for q's dims and ranks (q.allocate()d here;
/// the shells not decoded stay zero). Throws FormatError naming `what` when the stream is
/// corrupt or truncated (a full decode must consume it exactly).
void decode_coefficients(std::span<const unsigned char> bytes, QuantizedTucker& q, std::size_t shells,
                         const std::string& what);

}  // namespace tamr
