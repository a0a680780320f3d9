#pragma once
// Opening volumes by path, and creating writers by extension.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "tamr/volume/volume_sink.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

/// How to read a file whose format does not say everything (raw), and what to do with
/// non-finite samples.
struct OpenOptions {
    std::optional<Dims3> dims;   ///< raw: required
    std::optional<DType> dtype;  ///< raw: required
    std::size_t header_bytes = 0;  ///< raw: bytes to skip
    bool big_endian = false;       ///< raw: sample byte order
    NonFinite nonfinite = NonFinite::error;
};

/// Opens `spec`: a path whose extension picks the format — .nrrd .nhdr (NRRD), .nii .nii.gz
/// (NIfTI-1), .mha .mhd (MetaImage), .tif .tiff (multi-page TIFF), a directory or a pattern
/// "stack:DIR/NAME_*.tif" or "stack:DIR/NAME_%04d.tif" (a TIFF stack, one slice per file, sorted;
/// docs/volumes.md; a name that exists is always that file), .h5 .hdf5 with ":/dataset"
/// (HDF5), NAME_XxYxZ_floatP.zfp (a headerless ZFP stream of float32 at precision P, decoded
/// into memory), "synthetic:<dental|marschner-lobb|procedural>:X,Y,Z" (a generated volume, no disk),
/// anything else raw (needs dims and dtype). Throws InvalidArgument, FormatError or IoError
/// naming the file and what is wrong.
std::unique_ptr<VolumeSource> open_volume(const std::string& spec, const OpenOptions& options = {});

/// A writer for `path` by its extension: .raw, .nrrd (attached, raw encoding), .nhdr (header
/// plus a detached .raw), .tif/.tiff (multi-page). Throws InvalidArgument for other extensions.
std::unique_ptr<VolumeSink> create_volume(const std::filesystem::path& path, const VolumeInfo& info);

}  // namespace tamr
