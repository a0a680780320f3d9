#pragma once
// Averages in blocks of f x f x f voxels: the 2x2x2 means between the levels of both
// multiresolution models (Sec. 4.2, Sec. 5.2) and `tamr convert --downsample`. The one
// implementation the builders, the evaluation and the converter share.

#include <cstddef>
#include <span>

#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/volume_info.hpp"

namespace tamr {

/// ceil(dims / factor) per axis: the dims after averaging in blocks of `factor`.
Dims3 block_average_dims(const Dims3& dims, std::size_t factor);

/// Averages a slab in blocks of factor^3 voxels: each output voxel is the mean of the input
/// voxels of its block that exist, so the blocks at the far edges of an odd size average fewer
/// (an odd edge is averaged alone). `slices` are the slab's z slices, `width` x `height` floats
/// each (x fastest), any count; `out` receives ceil(slices.size() / factor) slices of
/// ceil(width / factor) x ceil(height / factor). Rows are spread over the thread pool. Throws
/// InvalidArgument for factor 0 or an `out` of another size.
void block_average(std::span<const float* const> slices, std::size_t width, std::size_t height, std::size_t factor,
                   std::span<float> out);

/// The whole order-3 tensor averaged in blocks of factor^3.
Tensor<float> block_average(TensorView<const float> volume, std::size_t factor = 2);

}  // namespace tamr
