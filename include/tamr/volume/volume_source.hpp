#pragma once
// Every consumer of volumes (decompose, compress, eval, convert) reads through a VolumeSource:
// z-slabs of any depth or sub-boxes, converted to float, with memory bounded by what is asked.

#include <cstddef>
#include <functional>
#include <memory>
#include <span>

#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/volume_info.hpp"

namespace tamr {

/// What to do with NaN or +-Inf samples of float volumes.
enum class NonFinite {
    error,  ///< throw FormatError naming the file and the voxel (default)
    zero,   ///< replace by 0
    clamp,  ///< replace +-Inf by the largest / smallest finite sample of the volume, NaN by 0
            ///< clamped into that range (one extra pass over the volume at the first one)
};

/// The largest magnitude a sample may have in a decomposition or a container: squares and sums
/// of millions of them still fit a float (about 3.4e38). Reading and converting allow any.
inline constexpr double kLargestSample = 1e30;

class VolumeSource {
public:
    virtual ~VolumeSource() = default;

    const VolumeInfo& info() const { return info_; }
    const Dims3& dims() const { return info_.dims; }
    /// Where the samples come from, for messages ("scan.nrrd", "dental 256x256x256").
    const std::string& name() const { return name_; }

    void set_nonfinite(NonFinite policy) { nonfinite_ = policy; }

    /// Reads slices [z0, z0 + depth) into out (X*Y*depth floats, x fastest, then y, then z).
    /// Throws InvalidArgument for a range outside the volume or a too small `out`, FormatError
    /// or IoError when the file is bad.
    void read_slab(std::size_t z0, std::size_t depth, std::span<float> out);

    /// Reads a box into out (box.voxels() floats, x fastest). Memory beyond `out`: at most one
    /// slab of the box's depth for formats without random access inside slices.
    void read_box(const Box& box, std::span<float> out);

    /// The whole volume as an X x Y x Z tensor (convenient for volumes that fit in memory).
    Tensor<float> read_all();

    /// The value range: the header's when it has one, otherwise one streaming pass over the
    /// samples in slabs of bounded size (cached). `progress` (may be empty) gets
    /// (slices done, slices total).
    ValueRange value_range(const std::function<void(std::size_t, std::size_t)>& progress = {});

    /// The min and max of slices [z0, z1) by one streaming pass (not cached, the header not
    /// consulted): {+inf, -inf} for no slices, ready for a min/max over parts (a distributed
    /// build's ranks scan their shares). `progress` gets (slices done, slices in the range).
    ValueRange scan_range(std::size_t z0, std::size_t z1, const std::function<void(std::size_t, std::size_t)>& progress = {});

    /// Slab depth whose float buffer stays within `bytes` (at least 1).
    std::size_t slab_depth_for(std::size_t bytes) const;

protected:
    VolumeSource(VolumeInfo info, std::string name) : info_(std::move(info)), name_(std::move(name)) {}

    /// The format's slab reader: out holds X*Y*depth floats; the range is already checked.
    virtual void do_read_slab(std::size_t z0, std::size_t depth, float* out) = 0;
    /// The format's box reader; the default reads whole slabs of the box's z range in chunks
    /// and crops them.
    virtual void do_read_box(const Box& box, float* out);

    VolumeInfo info_;
    std::string name_;

private:
    void apply_nonfinite(std::size_t z0, float* data, std::size_t count, const Dims3& extent, const Dims3& origin);
    ValueRange finite_range();  // min and max of the finite samples ({0, 0} if none)
    NonFinite nonfinite_ = NonFinite::error;
    std::optional<ValueRange> scanned_range_;
    std::optional<ValueRange> finite_range_;
};

}  // namespace tamr
