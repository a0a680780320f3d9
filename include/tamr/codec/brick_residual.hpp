#pragma once
// A coded brick's residual (docs/format.md, "Residual section"; docs/decisions.md, "Residuals
// for a point-wise error bound"): beyond the thesis, an error-bounded and lossless mode. The
// Tucker part of a brick captures its structure; what it leaves, the noise of a CT's body that a
// brick-wide basis spreads over every voxel, is coded voxel by voxel: a code q per inner voxel,
// the decoded voxel base + step·q where base is the Tucker reconstruction as its sample type
// holds it. Every decoded inner voxel then lies within the bound E of the original (integer types:
// step 2E + 1, E = 0 is lossless; float types: step just under 2E). The codes are entropy coded with the
// coefficients' adaptive binary coder: version 2 in contexts of the causal neighbours' magnitudes,
// the base's height in the box and whether it snapped to the brick's floor, the sign in those of
// the neighbours' signs (the residual of a Tucker part is spatially correlated).
//
// The base must be the same floats in the encoder and every decoder, whatever BLAS kernel each
// runs (tamr picks one per CPU): `residual_base` reconstructs the box in plain loops, each
// output summed in index order (this file is built without fused multiply-add contraction), so
// a rounding to the sample type never falls differently (the factor steps it uses come from a
// table, not libm: factor_step). Only full-rank decoding applies a residual (residual_applies):
// extraction, decode_brick(s) to float and to the renderer's 16-bit codes, Container::read, the
// Python module, the CPU renderer. The GPU reconstruction computes the Tucker part alone, so the
// GL renderer's loader uploads a bounded brick at full rank as CPU-decoded voxels.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "tamr/codec/brick_floor.hpp"
#include "tamr/core/dtype.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

class BrickPayload;

/// The voxels a residual covers: a box of the brick's stored cube (its inner voxels inside the
/// level), x fastest.
struct ResidualBox {
    std::array<std::uint32_t, 3> begin{}, size{};
    std::size_t voxels() const { return std::size_t(size[0]) * size[1] * size[2]; }
    bool operator==(const ResidualBox&) const = default;
};

/// How a residual's codes are entropy coded (docs/format.md, "Residual section"): version 1, as
/// container version 5 wrote them (payload flag bit 0), or version 2, what tamr writes (bit 1).
enum class ResidualCoding : std::uint8_t { v1 = 1, v2 = 2 };

/// The sample types a residual can bound: those a float holds exactly (u8, i8, u16, i16) and f32.
bool residual_supports(DType type);
/// The residual step for a bound of `max_error` sample units: 2E + 1 for integer types (E is
/// taken whole: floor(max_error)); for f32 just under 2E, by E·2^-12 and two float spacings at
/// `magnitude` (the largest |value| the box decodes to), so that the decoded float sum stays
/// within E. Throws InvalidArgument for a negative or non-finite bound, 0 on a float type, a
/// bound below the float resolution at `magnitude`, or a type residual_supports refuses.
float residual_step(double max_error, DType type, double magnitude = 0);

/// The base of `box`: the Tucker reconstruction from `payload`'s dequantized core and factors
/// (model 1: the payload's own; model 2: `factors`, the brick's blocks of the global bases, at
/// least the payload's ranks wide), floored, and for integer types rounded and clamped to the
/// type as extraction writes it. Deterministic (see above). `base` gets box.voxels() values.
void residual_base(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const ResidualBox& box,
                   const BrickFloor& floor, DType type, std::vector<float>& base);

/// Codes that bring every voxel within `max_error` of `original` (box order, as base): decoded
/// as apply_residual does. Throws InvalidArgument when a code would exceed 2^30 (a bound far
/// below the values' magnitude) and Error when float rounding leaves a voxel outside the bound.
std::vector<std::int32_t> residual_codes(std::span<const float> original, std::span<const float> base, float step,
                                         double max_error, DType type);

/// out[i] = base[i] + step·codes[i], clamped to the type's range (integer types; exact there).
void apply_residual(std::span<const float> base, std::span<const std::int32_t> codes, float step, DType type, float* out);

/// The entropy-coded stream of the codes of a box of `size` (contexts from `base`, `floor` and
/// the residual `step`, which the decoder has before it decodes).
std::vector<unsigned char> encode_residual(std::span<const std::int32_t> codes, const std::array<std::uint32_t, 3>& size,
                                           std::span<const float> base, const BrickFloor& floor, float step,
                                           ResidualCoding coding = ResidualCoding::v2);
/// Decodes what encode_residual wrote. Throws FormatError naming `what` when the stream is
/// corrupt, truncated or longer than its codes.
void decode_residual(std::span<const unsigned char> bytes, const std::array<std::uint32_t, 3>& size, std::span<const float> base,
                     const BrickFloor& floor, float step, ResidualCoding coding, std::vector<std::int32_t>& codes,
                     const std::string& what);

/// For an encoder: the residual of one brick's box against `original` (box order): the step
/// (residual_step at the box's largest magnitude), the entropy-coded stream to attach
/// (attach_residual) and the voxels it decodes to. Throws as residual_step and residual_codes.
struct CodedResidual {
    float step = 0;
    double bound = 0;  ///< the bound the codes hold: max_error's (whole for integer types), or one less
    /// With finer_lambda: what the bound one less saves in squared error and costs in stream
    /// bits against max_error's, whichever was kept (0 without).
    double finer_saved = 0, finer_bits = 0;
    ResidualCoding coding = ResidualCoding::v2;  ///< how `stream` is coded: attach it so
    std::vector<unsigned char> stream;
    std::vector<float> decoded;
};
/// `finer_lambda` finite and >= 0, an integer type and a bound E >= 1: the box is also coded at
/// E - 1, and of the two the one of the smaller squared error + finer_lambda · stream bits is
/// returned (a per-brick choice of bound that lets a target mix two: docs/decisions.md,
/// "Mixed bounds"). `bound` says which; every voxel is within E either way. +inf: coded at
/// E - 1 too for the trade (finer_saved, finer_bits), E's kept.
CodedResidual code_residual(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const ResidualBox& box,
                            const BrickFloor& floor, DType type, double max_error, std::span<const float> original,
                            double finer_lambda = NAN);

/// A builder's check of its bound before any work: none (< 0), or a rate–distortion build
/// (`coded`) of a type and bound residual_step accepts. Throws InvalidArgument.
void check_max_error(double max_error, bool coded, DType type);

/// Whether a decode of `payload` at `rank` (0: the stored rank) applies its residual: it has one
/// and the rank is its full rank.
bool residual_applies(const BrickPayload& payload, std::size_t rank);

/// For a decoder: replaces the residual box of a decoded cube (`edge`³ voxels, x fastest) by
/// base + step·code. Nothing when the payload has no residual. Throws FormatError naming `what`.
void apply_brick_residual(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const BrickFloor& floor,
                          DType type, float* cube, std::size_t edge, const std::string& what);

}  // namespace tamr
