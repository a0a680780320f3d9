#pragma once
// The geometry of a level's bricks on the full-resolution grid and the interpolation behind the
// LOD errors (Sec. 5.3): shared by the model-2 builder, which computes the errors, and the
// renderer, which composes levels with the same taps.

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tamr/hierarchy/octree.hpp"

namespace tamr {

/// The full-resolution rows [first, end) of the inner region of brick `index` along `mode` at `level`.
std::array<std::size_t, 2> brick_fine_rows(const Octree& octree, std::size_t level, std::size_t mode, std::size_t index);

/// The interpolation behind the LOD errors (and the LOD composition that shows them), one brick
/// and mode: the full-resolution rows `fine` of the brick's inner region and, for each, the two
/// level samples as rows of the brick's block (relative to its first row `block_first`, clamped
/// to the block) and the weight of the second. A fine voxel x sits at level coordinate
/// (x + 1/2) / 2^level - 1/2.
struct LodTaps {
    std::array<std::size_t, 2> fine{0, 0};
    std::size_t block_first = 0;
    std::vector<std::size_t> lo, hi;
    std::vector<double> weight;
};
LodTaps lod_taps(const Octree& octree, std::size_t level, std::size_t mode, std::size_t index);

/// A stored brick's border facing its neighbour in direction d (each of d's entries -1, 0 or
/// +1, not all 0), in rows of the brick's cube: the box [to, to + extent), and where the same
/// samples lie in the neighbour's cube, [from, from + extent), all inside the neighbour's inner
/// box. Copying them fills the border with what the neighbour itself decodes (stitched aprons:
/// docs/decisions.md). Per axis: d = -1: rows [0, border) from [inner, inner + border); d = +1:
/// [size - border, size) from [border, 2 border); d = 0: the inner rows [border, size - border).
struct ApronCopy {
    std::array<std::size_t, 3> to{}, from{}, extent{};
};
ApronCopy apron_copy(const Octree& octree, const std::array<int, 3>& d);

/// Calls f(d, neighbour) for each of the up to 26 bricks of `brick`'s level next to it (d: the
/// direction, entries -1, 0, +1), those inside the level's grid only.
template <class F>
void for_each_neighbour(const Octree& octree, const BrickId& brick, F&& f) {
    const auto& grid = octree.grid(brick.level);
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                if (dx == 0 && dy == 0 && dz == 0) continue;
                const std::array<int, 3> d{dx, dy, dz};
                BrickId other = brick;
                bool inside = true;
                for (std::size_t n = 0; n < 3; ++n) {
                    const std::int64_t q = std::int64_t(brick.position[n]) + d[n];
                    inside = inside && q >= 0 && q < std::int64_t(grid[n]);
                    other.position[n] = static_cast<std::uint32_t>(q);
                }
                if (inside) f(d, other);
            }
}

}  // namespace tamr
