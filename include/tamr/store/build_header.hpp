#pragma once
// The container header that goes with a build: the source's dims, type and spacing and the
// builder's brick geometry, rank, quantization and LOD ranks, in one place for every caller.
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/container.hpp"

namespace tamr {

ContainerHeader container_header(const VolumeInfo& source, const BrickedBuildOptions& options);
ContainerHeader container_header(const VolumeInfo& source, const GlobalBuildOptions& options);

}  // namespace tamr
