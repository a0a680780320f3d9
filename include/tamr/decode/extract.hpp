#pragma once
// Region extraction from a container: any box of any level at any rank, seamless across
// bricks (the inner regions tile each level exactly), streamed one brick row at a time.

#include <cstddef>
#include <functional>
#include <span>

#include "tamr/decode/brick_cache.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

struct ExtractRequest {
    std::size_t level = 0;
    std::size_t rank = 0;  ///< 0: the stored rank; otherwise 1..stored (Sec. 3.5 truncation)
    Box box;               ///< in level voxels; empty (all zero) = the whole level
};

/// The decoded brick (stored size^3 voxels) of an entry at rank k (0: stored; <= stored), by a
/// per-thread BrickDecoder; a constant brick is its value everywhere.
Tensor<float> decode_brick(const ContainerReader& reader, std::uint64_t node_id, std::size_t rank);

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
