#pragma once
// What a volume is, independent of its file format: dims, sample type, spacing, value range.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

#include "tamr/core/dtype.hpp"

namespace tamr {

using Dims3 = std::array<std::size_t, 3>;

/// An axis-aligned box of voxels [begin, end) per axis (x, y, z).
struct Box {
    Dims3 begin{0, 0, 0};
    Dims3 end{0, 0, 0};
    Dims3 size() const { return {end[0] - begin[0], end[1] - begin[1], end[2] - begin[2]}; }
    std::uint64_t voxels() const {
        const Dims3 s = size();
        return std::uint64_t(s[0]) * s[1] * s[2];
    }
};

/// The smallest and largest sample value ({0, 0} when empty).
struct ValueRange {
    double min = 0;
    double max = 0;
};

struct VolumeInfo {
    Dims3 dims{0, 0, 0};             ///< X, Y, Z in voxels; x varies fastest
    DType dtype = DType::f32;        ///< sample type as stored
    std::array<double, 3> spacing{1.0, 1.0, 1.0};  ///< voxel size per axis (file units, often mm)
    std::optional<ValueRange> range; ///< from the header when it states one
    double slope = 1.0;              ///< NIfTI scl_slope: physical = slope * stored + intercept (reported, not applied)
    double intercept = 0.0;
    std::string format;              ///< "raw", "nrrd", "nifti", "metaimage", "tiff", "hdf5", "synthetic"

    std::uint64_t voxels() const { return std::uint64_t(dims[0]) * dims[1] * dims[2]; }
    std::uint64_t bytes() const { return voxels() * dtype_size(dtype); }
    std::uint64_t slice_voxels() const { return std::uint64_t(dims[0]) * dims[1]; }
};

/// Throws InvalidArgument (naming `what`) unless every dim is >= 1 and the voxel count and
/// the byte count of `type` fit in 64 bits.
void check_dims(const Dims3& dims, DType type, const std::string& what);

/// "256x256x108"
std::string dims_to_string(const Dims3& dims);

}  // namespace tamr
