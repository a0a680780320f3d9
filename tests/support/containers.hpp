#pragma once
// A tensor built into a .tamr container of either model (through a real raw VolumeSource) and
// opened again: the fixture of the decode and render tests.
#include <memory>
#include <string>

#include "support/raw_source.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/store/container.hpp"

namespace tamr::test {

template <typename Options>
std::shared_ptr<const ContainerReader> build_container(const TempDir& dir, const Tensor<float>& volume, const Options& options,
                                                       const std::string& name = "v.tamr") {
    auto source = raw_source(dir, volume, name + ".raw");
    {
        ContainerWriter w(dir / name, container_header(source->info(), options));
        if constexpr (std::is_same_v<Options, GlobalBuildOptions>) build_global(*source, w, options);
        else build_bricked(*source, w, options);
        w.finish();
    }
    return ContainerReader::open(dir / name);
}

}  // namespace tamr::test
