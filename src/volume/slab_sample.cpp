#include "tamr/volume/slab_sample.hpp"

#include <algorithm>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr {

std::vector<std::pair<std::size_t, std::size_t>> sampled_slabs(std::size_t depth, std::size_t thickness, std::size_t stride) {
    if (thickness == 0 || stride == 0) throw InvalidArgument("a slab sample needs a thickness and a stride above 0");
    const std::size_t slabs = (depth + thickness - 1) / thickness;
    std::vector<std::pair<std::size_t, std::size_t>> kept;
    for (std::size_t j = stride / 2; j < slabs; j += stride) kept.emplace_back(j * thickness, std::min(thickness, depth - j * thickness));
    if (kept.empty() && slabs > 0) {
        const std::size_t j = slabs / 2;
        kept.emplace_back(j * thickness, std::min(thickness, depth - j * thickness));
    }
    return kept;
}

namespace {

class SlabSample final : public VolumeSource {
public:
    SlabSample(std::unique_ptr<VolumeSource> source, std::vector<std::pair<std::size_t, std::size_t>> slabs, VolumeInfo info,
               std::string name)
        : VolumeSource(std::move(info), std::move(name)), source_(std::move(source)), slabs_(std::move(slabs)) {}

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        const std::size_t slice = info_.slice_voxels();
        each_run(z0, depth, [&](std::size_t from, std::size_t count, std::size_t done) {
            source_->read_slab(from, count, std::span<float>(out + done * slice, count * slice));
        });
    }
    void do_read_box(const Box& box, float* out) override {
        const Dims3 size = box.size();
        const std::size_t slice = size[0] * size[1];
        each_run(box.begin[2], size[2], [&](std::size_t from, std::size_t count, std::size_t done) {
            const Box part{{box.begin[0], box.begin[1], from}, {box.end[0], box.end[1], from + count}};
            source_->read_box(part, std::span<float>(out + done * slice, count * slice));
        });
    }

private:
    // Calls read(source slice, slices, slices done before) for each run of sample slices
    // [z0, z0 + depth) that lies in one slab of the source.
    template <class Read>
    void each_run(std::size_t z0, std::size_t depth, Read&& read) const {
        std::size_t at = 0, done = 0;  // at: the sample slice where the slab begins
        for (const auto& [first, count] : slabs_) {
            const std::size_t begin = std::max(z0 + done, at), end = std::min(z0 + depth, at + count);
            if (begin < end) {
                read(first + (begin - at), end - begin, done);
                done += end - begin;
            }
            at += count;
        }
    }

    std::unique_ptr<VolumeSource> source_;
    std::vector<std::pair<std::size_t, std::size_t>> slabs_;
};

}  // namespace

std::unique_ptr<VolumeSource> sample_slabs(std::unique_ptr<VolumeSource> source, std::size_t thickness, std::size_t stride) {
    if (!source) throw InvalidArgument("sample_slabs: no source");
    auto slabs = sampled_slabs(source->dims()[2], thickness, stride);
    VolumeInfo info = source->info();
    info.dims[2] = 0;
    for (const auto& slab : slabs) info.dims[2] += slab.second;
    const std::string name = source->name() + " (1 in " + std::to_string(stride) + " of its " + std::to_string(thickness) + "-slice slabs)";
    return std::make_unique<SlabSample>(std::move(source), std::move(slabs), std::move(info), name);
}

}  // namespace tamr
