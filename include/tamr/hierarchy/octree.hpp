#pragma once
// Octree geometry of the multiresolution models (Sec. 4.1-4.2): level 0 is full resolution,
// level L has dims ceil(dims / 2^L), and each level is cut into bricks of `inner` voxels per
// axis, stored with `border` voxels of the neighbours on each side (32 = 28 + 2 + 2 for model 1).
// The root is the first level that fits one brick. Dims of any size: the last brick of an axis
// may reach past the volume; stored samples outside it repeat the edge (clamp to edge).

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tamr/volume/volume_info.hpp"

namespace tamr {

struct BrickId {
    std::uint32_t level = 0;
    std::array<std::uint32_t, 3> position{0, 0, 0};  ///< brick grid coordinates at that level
    friend bool operator==(const BrickId&, const BrickId&) = default;
};

class Octree {
public:
    /// Throws InvalidArgument unless inner >= 1 and every dim >= 1.
    Octree(const Dims3& dims, std::size_t inner, std::size_t border);

    const Dims3& dims() const { return levels_[0].dims; }
    std::size_t inner() const { return inner_; }
    std::size_t border() const { return border_; }
    /// Edge of a stored brick: inner + 2 border.
    std::size_t brick_size() const { return inner_ + 2 * border_; }
    std::size_t level_count() const { return levels_.size(); }

    /// Dims of level L: ceil(dims / 2^L).
    const Dims3& level_dims(std::size_t level) const { return levels_.at(level).dims; }
    /// Bricks per axis at level L: ceil(level dims / inner).
    const std::array<std::uint32_t, 3>& grid(std::size_t level) const { return levels_.at(level).grid; }
    std::uint64_t brick_count(std::size_t level) const;
    std::uint64_t total_bricks() const;

    /// Linear node id: bricks of level 0 first (x fastest), then level 1, ... (the index order
    /// of the container).
    std::uint64_t node_id(const BrickId& brick) const;
    BrickId brick(std::uint64_t node_id) const;
    /// The brick of level + 1 that covers this one; the root has none (throws InvalidArgument).
    BrickId parent(const BrickId& brick) const;
    /// The up to eight bricks of level - 1 under this one (fewer at the far edges).
    std::vector<BrickId> children(const BrickId& brick) const;

    /// The inner region of a brick in level voxels, clipped to the level's dims.
    Box inner_box(const BrickId& brick) const;
    /// The stored region, inner +- border, not clipped (may leave the level).
    std::array<std::int64_t, 3> stored_origin(const BrickId& brick) const;

private:
    struct Level {
        Dims3 dims;
        std::array<std::uint32_t, 3> grid;
        std::uint64_t first = 0;
    };
    std::vector<Level> levels_;
    std::size_t inner_;
    std::size_t border_;
};

}  // namespace tamr
