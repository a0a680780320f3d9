#pragma once
// A volume in a caller's memory (a numpy array, a simulation's buffer) as a VolumeSource: read
// in place through its strides, converted to float one box at a time, never copied whole.

#include <array>
#include <cstddef>
#include <memory>
#include <string>

#include "tamr/core/dtype.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

/// Samples of `dtype` at data + x*strides[0] + y*strides[1] + z*strides[2] (strides in
/// elements, any sign order: x fastest, z fastest or any other), dims X, Y, Z. The memory must
/// outlive every source made from it and not change while one reads it.
struct ArrayView {
    const void* data = nullptr;
    DType dtype = DType::f32;
    Dims3 dims{0, 0, 0};
    std::array<std::ptrdiff_t, 3> strides{0, 0, 0};
    std::array<double, 3> spacing{1, 1, 1};

    /// x fastest, then y, then z (a C-order numpy array of shape (z, y, x)).
    static ArrayView contiguous(const void* data, DType dtype, const Dims3& dims);
};

/// A source over `array` (format "array", named `name`). Throws InvalidArgument for a null
/// pointer with voxels, zero dims or strides that make two voxels share an element.
std::unique_ptr<VolumeSource> make_array_source(const ArrayView& array, std::string name = "array");

}  // namespace tamr
