#pragma once
// Where the builders put their bricks. The container writer (module store) is one; tests use
// others. Implementations are called from many threads at once.

#include <array>
#include <cstdint>
#include <span>

#include "tamr/codec/brick_floor.hpp"
#include "tamr/hierarchy/octree.hpp"

namespace tamr {

inline constexpr std::size_t kMaxLodRanks = 8;

class BrickSink {
public:
    virtual ~BrickSink() = default;
    /// One brick's payload, the RMSE per LOD rank (model 2; zeros otherwise) and its floor
    /// (the rate–distortion mode; inactive otherwise). Thread safe.
    virtual void add_brick(const BrickId& brick, std::span<const unsigned char> payload, std::uint32_t rank,
                           const std::array<float, kMaxLodRanks>& lod_errors, const BrickFloor& floor = {}) = 0;
    /// A constant (empty) brick: its value, no payload. Thread safe.
    virtual void add_constant_brick(const BrickId& brick, float value,
                                    const std::array<float, kMaxLodRanks>& lod_errors = {}) = 0;
    /// The value range of the source, known only at the end of a streaming build.
    virtual void set_range(const ValueRange& range) = 0;
    /// The serialized global bases (model 2), before any brick.
    virtual void set_bases(std::span<const unsigned char> bases) = 0;
};

}  // namespace tamr
