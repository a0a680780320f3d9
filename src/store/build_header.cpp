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
    return h;
}

ContainerHeader container_header(const VolumeInfo& source, const GlobalBuildOptions& o) {
    ContainerHeader h = from_source(source);
    h.model = ModelType::global;
    h.inner = static_cast<std::uint32_t>(o.inner);
    h.border = static_cast<std::uint32_t>(o.border);
    h.rank = static_cast<std::uint32_t>(o.rank);
    h.quantization = o.quantization;
    h.lod_ranks = o.lod_ranks;
    return h;
}

}  // namespace tamr
