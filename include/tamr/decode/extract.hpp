#pragma once
// Region extraction from a container: any box of any level at any rank, seamless across
// bricks (the inner regions tile each level exactly), streamed one brick row at a time.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>

#include "tamr/decode/brick_cache.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

class BrickPayload;

struct ExtractRequest {
    std::size_t level = 0;
    std::size_t rank = 0;  ///< 0: the stored rank; otherwise 1..stored (Sec. 3.5 truncation)
    Box box;               ///< in level voxels; empty (all zero) = the whole level
};

/// The decoded brick (stored size^3 voxels) of an entry at rank k (0: stored; <= stored), by a
/// per-thread BrickDecoder; a constant brick is its value everywhere.
Tensor<float> decode_brick(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank);
/// The same into `out` (size^3 floats), allocating nothing in steady state.
void decode_brick_into(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank, float* out);
/// A batch: brick i of `nodes` into out[i * size^3, (i + 1) * size^3), the bricks spread over the
/// thread pool with single-threaded BLAS per task. Throws InvalidArgument when `out` does not
/// hold the batch, for an unknown node or a rank above the stored one.
void decode_bricks(const ContainerReader& reader, std::span<const std::uint64_t> nodes, std::size_t rank, std::span<float> out);
/// The same as 16-bit values over the volume's range (header().range -> 0..65535), the form a
/// renderer's texture atlas holds.
void decode_bricks(const ContainerReader& reader, std::span<const std::uint64_t> nodes, std::size_t rank,
                   std::span<std::uint16_t> out);
/// One brick as decode_bricks' 16-bit form, from its payload already parsed by the caller
/// (BrickPayload::parse of reader.payload(node_id) with limits of the brick edge and `rank`, and
/// check_payload_fits_entry): a renderer's loader that parsed it for the GPU does not parse it
/// again. Throws InvalidArgument for a constant brick or an `out` of another size.
void decode_parsed_brick(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload, std::size_t rank,
                         std::span<std::uint16_t> out);

/// Calls `slab(z0, depth, data)` for consecutive slabs of the box (x fastest, box.size()[0] *
/// box.size()[1] * depth floats), in order. Throws InvalidArgument for a level, rank or box
/// outside the container. With a cache, decoded bricks are looked up and kept there.
void extract(const ContainerReader& reader, const ExtractRequest& request,
             const std::function<void(std::size_t, std::size_t, std::span<const float>)>& slab,
             DecodedBrickCache* cache = nullptr);

/// The whole region as a tensor (for regions that fit in memory).
Tensor<float> extract_region(const ContainerReader& reader, const ExtractRequest& request,
                             DecodedBrickCache* cache = nullptr);

}  // namespace tamr
