#pragma once
// A brick's floor (docs/decisions.md, "Brick floors"; docs/format.md, index entry flag 2): the
// decoded voxels of a brick below `value + margin` are `value`, the brick's smallest sample. A
// Tucker brick rings around an edge into a flat background (air, the zeros outside a CT's field
// of view); the floor snaps that ringing back to the background, one compare per voxel in every
// decoder (CPU, GPU), no coefficients. The rate–distortion builders choose it per brick from what
// the brick decodes to; the fixed-rank scheme of the thesis has none.

#include <array>
#include <cstddef>
#include <limits>

#include "tamr/core/dtype.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

struct BrickFloor {
    bool active = false;
    float value = 0;   ///< the brick's smallest sample
    float margin = 0;  ///< >= 0: voxels below value + margin become value

    /// Voxels below this become `value`; -inf when inactive (nothing does).
    float limit() const { return active ? value + margin : -std::numeric_limits<float>::infinity(); }
    /// What a container may record (docs/format.md, entry flag 2): inactive, or a finite value
    /// and margin >= 0 whose limit is finite. NaN fails every comparison, so it is refused.
    bool valid() const {
        const float inf = std::numeric_limits<float>::infinity();
        return !active || (value > -inf && value < inf && margin >= 0 && margin < inf && limit() < inf);
    }
    bool operator==(const BrickFloor&) const = default;
};

/// Applies the floor to decoded voxels in place (nothing when inactive). Vectorizes.
void apply_floor(const BrickFloor& floor, float* voxels, std::size_t count);

/// The floor that minimizes the squared error of `decoded` against `original` over the inner
/// voxels ([inner[n][0], inner[n][1]) per axis: what extraction writes, rounded to `type` for
/// integer types); the border is not optimized (the renderer takes it from the neighbours).
/// Its value is the smallest sample of the whole cube, so no voxel is flattened below a sample
/// the brick holds; margins are tried on a grid of at most 1024 steps up to a quarter of the
/// cube's range (whole sample units plus a half for integer types, so that a margin falls
/// between rounded values), compared in float as the decoders do. Inactive where no floor
/// lowers the error. One pass and a prefix sum, no sort.
BrickFloor choose_floor(TensorView<const float> original, TensorView<const float> decoded,
                        const std::array<std::array<std::size_t, 2>, 3>& inner, DType type);

}  // namespace tamr
