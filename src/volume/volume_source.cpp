#include "tamr/volume/volume_source.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

std::string box_to_string(const Box& b) {
    return "[" + std::to_string(b.begin[0]) + "," + std::to_string(b.begin[1]) + "," + std::to_string(b.begin[2]) +
           ")-(" + std::to_string(b.end[0]) + "," + std::to_string(b.end[1]) + "," + std::to_string(b.end[2]) + ")";
}

}  // namespace

std::size_t VolumeSource::slab_depth_for(std::size_t bytes) const {
    const std::uint64_t slice = std::max<std::uint64_t>(1, info_.slice_voxels() * sizeof(float));
    return static_cast<std::size_t>(std::clamp<std::uint64_t>(bytes / slice, 1, std::max<std::size_t>(1, info_.dims[2])));
}

void VolumeSource::read_slab(std::size_t z0, std::size_t depth, std::span<float> out) {
    if (depth == 0) return;
    if (z0 + depth > info_.dims[2] || z0 + depth < z0)
        throw InvalidArgument(name_ + ": slab [" + std::to_string(z0) + ", " + std::to_string(z0 + depth) +
                              ") outside the " + std::to_string(info_.dims[2]) + " slices");
    const std::uint64_t count = info_.slice_voxels() * depth;
    if (out.size() < count)
        throw InvalidArgument(name_ + ": slab buffer of " + std::to_string(out.size()) + " floats, " +
                              std::to_string(count) + " needed");
    do_read_slab(z0, depth, out.data());
    apply_nonfinite(z0, out.data(), count, {info_.dims[0], info_.dims[1], depth}, {0, 0, z0});
}

void VolumeSource::read_box(const Box& box, std::span<float> out) {
    for (std::size_t n = 0; n < 3; ++n)
        if (box.begin[n] >= box.end[n] || box.end[n] > info_.dims[n])
            throw InvalidArgument(name_ + ": box " + box_to_string(box) + " is empty or leaves the volume " +
                                  dims_to_string(info_.dims));
    if (out.size() < box.voxels())
        throw InvalidArgument(name_ + ": box buffer of " + std::to_string(out.size()) + " floats, " +
                              std::to_string(box.voxels()) + " needed");
    do_read_box(box, out.data());
    apply_nonfinite(box.begin[2], out.data(), box.voxels(), box.size(), box.begin);
}

void VolumeSource::do_read_box(const Box& box, float* out) {
    const Dims3 size = box.size();
    const std::size_t x_dim = info_.dims[0], y_dim = info_.dims[1];
    // Whole slices of the box's z range, a chunk at a time (at most 64 MiB of floats).
    const std::size_t chunk = std::min(size[2], slab_depth_for(std::size_t{64} << 20));
    std::vector<float> slab(info_.slice_voxels() * chunk);
    for (std::size_t z = 0; z < size[2]; z += chunk) {
        const std::size_t depth = std::min(chunk, size[2] - z);
        do_read_slab(box.begin[2] + z, depth, slab.data());
        for (std::size_t k = 0; k < depth; ++k)
            for (std::size_t y = 0; y < size[1]; ++y) {
                const float* src = slab.data() + x_dim * ((box.begin[1] + y) + y_dim * k) + box.begin[0];
                std::copy_n(src, size[0], out + size[0] * (y + size[1] * (z + k)));
            }
    }
}

Tensor<float> VolumeSource::read_all() {
    Tensor<float> volume(Shape{info_.dims[0], info_.dims[1], info_.dims[2]}, uninitialized);
    read_slab(0, info_.dims[2], volume.values());
    return volume;
}

ValueRange VolumeSource::value_range(const std::function<void(std::size_t, std::size_t)>& progress) {
    if (info_.range) return *info_.range;
    if (scanned_range_) return *scanned_range_;
    const ValueRange r = scan_range(0, info_.dims[2], progress);
    scanned_range_ = info_.voxels() ? r : ValueRange{};
    return *scanned_range_;
}

ValueRange VolumeSource::scan_range(std::size_t z0, std::size_t z1, const std::function<void(std::size_t, std::size_t)>& progress) {
    if (z0 > z1 || z1 > info_.dims[2]) throw InvalidArgument(name_ + ": slices [" + std::to_string(z0) + ", " + std::to_string(z1) + ") outside the volume");
    const std::size_t depth = slab_depth_for(std::size_t{64} << 20);
    std::vector<float> slab(info_.slice_voxels() * std::min(depth, std::max<std::size_t>(1, z1 - z0)));
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t z = z0; z < z1; z += depth) {
        const std::size_t d = std::min(depth, z1 - z);
        const std::size_t count = info_.slice_voxels() * d;
        read_slab(z, d, std::span(slab).first(count));
        if (count == 0) continue;
        const auto [mn, mx] = std::minmax_element(slab.begin(), slab.begin() + static_cast<std::ptrdiff_t>(count));
        lo = std::min(lo, static_cast<double>(*mn));
        hi = std::max(hi, static_cast<double>(*mx));
        if (progress) progress(z + d - z0, z1 - z0);
    }
    return {lo, hi};
}

ValueRange VolumeSource::finite_range() {
    if (finite_range_) return *finite_range_;
    const std::size_t depth = slab_depth_for(std::size_t{64} << 20);
    std::vector<float> slab(info_.slice_voxels() * depth);
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t z = 0; z < info_.dims[2]; z += depth) {
        const std::size_t d = std::min(depth, info_.dims[2] - z);
        do_read_slab(z, d, slab.data());
        for (std::size_t i = 0; i < info_.slice_voxels() * d; ++i)
            if (std::isfinite(slab[i])) lo = std::min(lo, double(slab[i])), hi = std::max(hi, double(slab[i]));
    }
    finite_range_ = lo <= hi ? ValueRange{lo, hi} : ValueRange{0, 0};
    return *finite_range_;
}

void VolumeSource::apply_nonfinite(std::size_t z0, float* data, std::size_t count, const Dims3& extent,
                                   const Dims3& origin) {
    (void)z0;
    if (!dtype_is_float(info_.dtype)) return;
    const auto where = [&](std::size_t i) {
        const std::size_t x = i % extent[0], y = (i / extent[0]) % extent[1], z = i / (extent[0] * extent[1]);
        return "voxel (" + std::to_string(origin[0] + x) + ", " + std::to_string(origin[1] + y) + ", " +
               std::to_string(origin[2] + z) + ")";
    };
    for (std::size_t i = 0; i < count; ++i) {
        const float v = data[i];
        if (std::isfinite(v)) continue;
        switch (nonfinite_) {
            case NonFinite::error:
                throw FormatError(name_ + ": " + (std::isnan(v) ? "NaN" : "infinite value") + " at " + where(i) +
                                  "; use --nonfinite=zero|clamp to accept");
            case NonFinite::zero:
                data[i] = 0.f;
                break;
            case NonFinite::clamp: {
                const ValueRange r = finite_range();
                const float lo = static_cast<float>(r.min), hi = static_cast<float>(r.max);
                data[i] = std::isnan(v) ? std::clamp(0.f, lo, hi) : (v > 0 ? hi : lo);
                break;
            }
        }
    }
}

}  // namespace tamr
