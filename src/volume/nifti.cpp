// NIfTI-1 (nifti.nimh.nih.gov/nifti-1): a 348-byte binary header, then the samples at
// vox_offset, in one .nii file (magic "n+1"), a .hdr/.img pair ("ni1"), or a gzipped .nii.gz.

#include "tamr/config.hpp"
#if TAMR_WITH_ZLIB
#include <zlib.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <string>

#include "formats.hpp"
#include "tamr/core/error.hpp"

namespace tamr::detail {

namespace {

constexpr std::size_t kHeaderSize = 348;

struct Fields {
    std::array<unsigned char, kHeaderSize> bytes{};
    bool swap = false;

    template <class V>
    V get(std::size_t offset) const {
        unsigned char b[sizeof(V)];
        std::memcpy(b, bytes.data() + offset, sizeof(V));
        if (swap) std::reverse(b, b + sizeof(V));
        V v;
        std::memcpy(&v, b, sizeof(V));
        return v;
    }
};

DType nifti_type(int code, const std::string& file) {
    switch (code) {
        case 2: return DType::u8;
        case 4: return DType::i16;
        case 8: return DType::i32;
        case 16: return DType::f32;
        case 64: return DType::f64;
        case 256: return DType::i8;
        case 512: return DType::u16;
        case 768: return DType::u32;
        default:
            throw FormatError(file + ": NIfTI datatype " + std::to_string(code) +
                              " is not supported (scalar 8, 16, 32-bit integers, float32, float64)");
    }
}


}  // namespace

std::unique_ptr<VolumeSource> open_nifti(const std::filesystem::path& path, const OpenOptions& options) {
    (void)options;
    const std::string file = path.string();
    const bool gzipped = ends_with(file, ".gz");
    Fields h;
    if (gzipped) {
#if !TAMR_WITH_ZLIB
        throw Unsupported(file + ": gzip-compressed data needs a tamr built with -DTAMR_WITH_ZLIB=ON");
#else
        gzFile gz = gzopen(file.c_str(), "rb");
        if (!gz) throw IoError("cannot open " + file);
        const int got = gzread(gz, h.bytes.data(), kHeaderSize);
        gzclose(gz);
        if (got != static_cast<int>(kHeaderSize))
            throw FormatError(file + ": shorter than a NIfTI-1 header (" + std::to_string(std::max(got, 0)) + " of 348 bytes)");
#endif
    } else {
        std::FILE* f = std::fopen(file.c_str(), "rb");
        if (!f) throw IoError("cannot open " + file);
        const std::size_t got = std::fread(h.bytes.data(), 1, kHeaderSize, f);
        std::fclose(f);
        if (got != kHeaderSize)
            throw FormatError(file + ": shorter than a NIfTI-1 header (" + std::to_string(got) + " of 348 bytes)");
    }
    std::int32_t sizeof_hdr = h.get<std::int32_t>(0);
    if (sizeof_hdr != 348) {
        h.swap = true;
        sizeof_hdr = h.get<std::int32_t>(0);
        if (sizeof_hdr != 348) throw FormatError(file + ": not a NIfTI-1 file (sizeof_hdr is not 348)");
    }
    const std::string magic(reinterpret_cast<const char*>(h.bytes.data() + 344), 3);
    if (magic != "n+1" && magic != "ni1") throw FormatError(file + ": NIfTI magic '" + magic + "' is not n+1 or ni1");
    const int ndim = h.get<std::int16_t>(40);
    if (ndim < 2 || ndim > 7) throw FormatError(file + ": NIfTI dim[0] = " + std::to_string(ndim) + " is not 2 to 7");
    VolumeInfo info;
    info.format = "nifti";
    for (int n = 1; n <= 7; ++n) {
        const int d = h.get<std::int16_t>(static_cast<std::size_t>(40 + 2 * n));
        if (n <= ndim && d < 1) throw FormatError(file + ": NIfTI dim[" + std::to_string(n) + "] = " + std::to_string(d));
        if (n <= 3) info.dims[n - 1] = n <= ndim ? static_cast<std::size_t>(d) : 1;
        else if (n <= ndim && d != 1)
            throw FormatError(file + ": NIfTI volume has " + std::to_string(ndim) + " dimensions with dim[" +
                              std::to_string(n) + "] = " + std::to_string(d) + "; only scalar 3D volumes are read");
    }
    info.dtype = nifti_type(h.get<std::int16_t>(70), file);
    const int bitpix = h.get<std::int16_t>(72);
    if (bitpix != static_cast<int>(8 * dtype_size(info.dtype)))
        throw FormatError(file + ": NIfTI bitpix " + std::to_string(bitpix) + " does not match its datatype");
    for (int n = 0; n < 3; ++n) {
        const float p = h.get<float>(static_cast<std::size_t>(76 + 4 * (n + 1)));
        if (!std::isfinite(p))
            throw FormatError(file + ": NIfTI pixdim[" + std::to_string(n + 1) + "] = " + std::to_string(p) +
                              " is not a finite spacing");
        if (p != 0) info.spacing[static_cast<std::size_t>(n)] = std::abs(static_cast<double>(p));
    }
    const float vox_offset = h.get<float>(108);
    const float slope = h.get<float>(112), intercept = h.get<float>(116);
    if (!std::isfinite(slope) || !std::isfinite(intercept))
        throw FormatError(file + ": NIfTI scl_slope " + std::to_string(slope) + " / scl_inter " + std::to_string(intercept) +
                          " are not finite");
    if (slope != 0) {
        info.slope = slope;
        info.intercept = intercept;
    }
    check_dims(info.dims, info.dtype, file);
    const bool big_endian = h.swap;  // the host is little endian
    // vox_offset is a float: it must be a finite whole number of bytes, past the header in a .nii,
    // and leave room for the samples in the file that holds them (open_raw checks the end).
    const bool pair = magic == "ni1";
    std::filesystem::path data_path = path;
    if (pair) {
        data_path.replace_extension(".img");
        if (!std::filesystem::exists(data_path))
            throw NotFound(file + ": its image file " + data_path.string() + " does not exist");
    }
    const double lowest = pair ? 0.0 : 348.0;
    double highest = 1099511627776.0;  // gzip: the decompressed stream's length is not known yet
    if (!gzipped) {
        std::error_code ec;
        const auto size = std::filesystem::file_size(data_path, ec);
        if (ec) throw IoError("cannot read the size of " + data_path.string() + ": " + ec.message());
        highest = static_cast<double>(size);
    }
    const double voxels_at = vox_offset;
    if (!std::isfinite(voxels_at) || voxels_at != std::floor(voxels_at) || voxels_at < lowest || voxels_at > highest)
        throw FormatError(file + ": NIfTI vox_offset " + std::to_string(voxels_at) + " is not a whole number of bytes in [" +
                          std::to_string(static_cast<long long>(lowest)) + ", " +
                          std::to_string(static_cast<long long>(highest)) + "] (" +
                          (gzipped ? std::string("a limit for gzip") : "the size of " + data_path.string()) + ")");
    const auto offset = static_cast<std::size_t>(voxels_at);
    if (pair) return open_raw(data_path, info, offset, big_endian, false);
    if (gzipped) return open_gzip_raw(path, info, 0, offset, big_endian);
    return open_raw(path, info, offset, big_endian, false);
}

}  // namespace tamr::detail
