#pragma once
// A sample of a volume's z-slabs read as one smaller volume: what a rate–distortion target's
// search builds its early trials on, so that a large volume is not built whole 5 to 19 times
// (docs/decisions.md, "Trials on a sample of the slabs").

#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "tamr/volume/volume_source.hpp"

namespace tamr {

/// The slabs of `thickness` slices that a sample of every `stride`-th one keeps: slab j (slices
/// [j·thickness, min((j + 1)·thickness, Z))) for j = stride/2, stride/2 + stride, ... — at
/// least one, the middle one where stride/2 is past the last; each as (first slice, depth).
/// Throws InvalidArgument for a thickness or stride of 0.
std::vector<std::pair<std::size_t, std::size_t>> sampled_slabs(std::size_t depth, std::size_t thickness, std::size_t stride);

/// `source`'s slabs of sampled_slabs(Z, thickness, stride) stacked in z as a volume of X x Y x
/// (their depth), named "<name> (1 in <stride> of its <thickness>-slice slabs)"; the same sample
/// type, spacing and stated range. Reads go to `source` (slabs and boxes).
std::unique_ptr<VolumeSource> sample_slabs(std::unique_ptr<VolumeSource> source, std::size_t thickness, std::size_t stride);

}  // namespace tamr
