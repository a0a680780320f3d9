// The readers and writers of formats this build was configured without: each throws
// Unsupported naming the CMake option that builds it (CMakeLists.txt, "Optional components").
#include "formats.hpp"
#include "tamr/config.hpp"
#include "tamr/core/error.hpp"

namespace tamr::detail {

namespace {

[[noreturn, maybe_unused]] void unsupported(const std::filesystem::path& path, const char* what, const char* option) {
    throw Unsupported(path.string() + ": " + what + " needs a tamr built with -D" + option + "=ON");
}

}  // namespace

#if !TAMR_WITH_ZLIB
std::unique_ptr<VolumeSource> open_gzip_raw(const std::filesystem::path& path, VolumeInfo, std::size_t, std::size_t, bool) {
    unsupported(path, "gzip-compressed data", "TAMR_WITH_ZLIB");
}
#endif

#if !TAMR_WITH_TIFF
std::unique_ptr<VolumeSource> open_tiff(const std::filesystem::path& path, const OpenOptions&) {
    unsupported(path, "TIFF input", "TAMR_WITH_TIFF");
}
std::unique_ptr<VolumeSource> open_tiff_stack(std::vector<std::filesystem::path> files, const OpenOptions&) {
    unsupported(files.empty() ? std::filesystem::path("stack:") : files.front(), "TIFF input", "TAMR_WITH_TIFF");
}
std::unique_ptr<VolumeSink> create_tiff(const std::filesystem::path& path, const VolumeInfo&) {
    unsupported(path, "TIFF output", "TAMR_WITH_TIFF");
}
#endif

#if !TAMR_WITH_HDF5
std::unique_ptr<VolumeSource> open_hdf5(const std::filesystem::path& file, const std::string&, const OpenOptions&) {
    unsupported(file, "HDF5 input", "TAMR_WITH_HDF5");
}
#endif

#if !TAMR_WITH_ZFP
std::unique_ptr<VolumeSource> open_zfp_stream(const std::filesystem::path& path, const OpenOptions&) {
    unsupported(path, "ZFP stream input", "TAMR_WITH_ZFP");
}
#endif

}  // namespace tamr::detail
