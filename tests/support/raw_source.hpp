#pragma once
// A tensor written as a raw file and opened again: builds then go through a real VolumeSource.
#include <memory>
#include <string>

#include "support/temp_dir.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr::test {

inline std::unique_ptr<VolumeSource> raw_source(const TempDir& dir, const Tensor<float>& volume, const std::string& name = "v.raw") {
    write_raw(dir / name, volume.view(), DType::f32);
    OpenOptions o;
    o.dims = Dims3{volume.dim(0), volume.dim(1), volume.dim(2)};
    o.dtype = DType::f32;
    return open_volume((dir / name).string(), o);
}

}  // namespace tamr::test
