#pragma once
// Whole-volume conveniences over open_volume()/create_volume() for volumes that fit in memory,
// and statistics of tensors.

#include <cstddef>
#include <filesystem>

#include "tamr/core/dtype.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/volume_info.hpp"

namespace tamr {

/// Reads a whole headerless raw file (x fastest, little endian) into float. The file must hold
/// exactly header_bytes + numel(dims) * dtype_size(type) bytes; every dim must be at least 1.
/// Throws InvalidArgument for bad dims, FormatError for a size mismatch (naming both sizes),
/// IoError if unreadable.
Tensor<float> read_raw(const std::filesystem::path& path, const Shape& dims, DType type,
                       std::size_t header_bytes = 0);

/// Writes `volume` as raw samples of `type`: integer types round to nearest and clamp to the
/// type's range. Written to a temporary name and renamed. Throws IoError.
void write_raw(const std::filesystem::path& path, TensorView<const float> volume, DType type);

/// The smallest and largest value of a tensor ({0, 0} when empty).
template <class T>
ValueRange value_range(TensorView<const T> volume);

}  // namespace tamr
