#pragma once
// CPU reconstruction of one brick from its payload (Sec. 3.6): the leading rank-K factor columns
// and K^3 core block are dequantized straight into the product inputs, then three n-mode
// products as GEMMs in the cheapest order (the intermediate grows K^3 -> S K^2 -> S^2 K -> S^3).
// A decoder owns its work buffers: decoding bricks of one size allocates nothing after the
// first. One decoder per thread (not thread safe); call from pool tasks with single-threaded BLAS.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "tamr/codec/brick_floor.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// 16-bit codes of decoded values over [lo, lo + 65535 / scale]: round((v - lo) * scale),
/// clamped to 0..65535 (the form a renderer's texture atlas holds). Vectorizes.
void to_u16(const float* in, std::size_t count, float lo, float scale, std::uint16_t* out);

class BrickDecoder {
public:
    /// Decodes a model-1 payload at rank k (0: its stored rank; at most the stored rank) into
    /// `out`, which must hold dims^3 floats (x fastest). Throws InvalidArgument for a bad rank
    /// or a core-only payload.
    void decode(const BrickPayload& payload, std::size_t k, float* out);
    /// Decodes a model-2 core at rank k (0: stored; above a mode's stored rank: that rank) on
    /// the brick's global bases (S_n x R_n each, GlobalBases::decode_factor) into `out`
    /// (S_1 S_2 S_3 floats). Throws InvalidArgument when the bases do not fit the core.
    void decode(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors, float* out);

    /// The same straight to 16-bit codes (to_u16 with lo and scale), the last product in
    /// cache-sized z-chunks converted as they come; `floor` (the entry's) applied before.
    void decode_u16(const BrickPayload& payload, std::size_t k, float lo, float scale, std::uint16_t* out,
                    const BrickFloor& floor);
    void decode_u16(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors, float lo,
                    float scale, std::uint16_t* out, const BrickFloor& floor);
    /// Useful FLOPs of the three products for an S^3 brick at rank K: 2 S K^3 + 2 S^2 K^2 + 2 S^3 K.
    static double flops(std::size_t size, std::size_t k);

private:
    struct Prepared {
        TensorView<const float> last;  // the factor of the last product, S3 x K3
        std::array<std::size_t, 3> dims;
    };
    Prepared prepare(const BrickPayload& payload, std::size_t k);
    Prepared prepare(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors);
    void finish(const Prepared& p, float* out);
    void finish(const Prepared& p, float lo, float scale, std::uint16_t* out, const BrickFloor& floor);
    Tensor<float> chunk_;
    Tensor<float> core_;
    Tensor<float> factors_[3];
    Tensor<float> first_, second_;
};

}  // namespace tamr
