#include "tamr/store/build_header.hpp"

namespace tamr {

namespace {

ContainerHeader from_source(const VolumeInfo& source) {
    ContainerHeader h;
    h.dtype = source.dtype;
    h.dims = source.dims;
    h.spacing = source.spacing;
    return h;
}

}  // namespace

ContainerHeader container_header(const VolumeInfo& source, const BrickedBuildOptions& o) {
    ContainerHeader h = from_source(source);
    h.model = ModelType::bricked;
    h.inner = static_cast<std::uint32_t>(o.inner);
    h.border = static_cast<std::uint32_t>(o.border);
    h.rank = static_cast<std::uint32_t>(o.rank);
    h.quantization = o.quantization;
    if (o.step.step > 0) {
        // Ranks follow per brick and mode from the step: the header's rank is their bound.
        h.rank = h.inner + 2 * h.border;
        h.quantization = coded_quantization_scheme();
        h.step = o.step.step;
    }
    return h;
}

ContainerHeader container_header(const VolumeInfo& source, const GlobalBuildOptions& o) {
    ContainerHeader h = from_source(source);
    h.model = ModelType::global;
    h.inner = static_cast<std::uint32_t>(o.inner);
    h.border = static_cast<std::uint32_t>(o.border);
    // The rank the bases will have: below R when the volume is smaller than R.
    h.rank = static_cast<std::uint32_t>(global_bases_rank(source.dims, o.rank));
    h.quantization = o.quantization;
    if (o.step.step > 0) {
        h.quantization = coded_quantization_scheme();
        h.step = o.step.step;
    }
    h.lod_ranks = o.lod_ranks;
    return h;
}

}  // namespace tamr
