#pragma once
// The per-format readers and writers behind open_volume() and create_volume(). Internal to
// the volume module: one file per format (raw.cpp, nrrd.cpp, nifti.cpp, metaimage.cpp,
// tiff.cpp, hdf5.cpp).

#include <cctype>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "tamr/volume/open_volume.hpp"

namespace tamr::detail {

/// A raw sample file, memory-mapped: `offset` bytes of header, then X*Y*Z samples.
/// Throws FormatError if the file is smaller than offset + samples (or, when `exact`, differs).
std::unique_ptr<VolumeSource> open_raw(const std::filesystem::path& path, VolumeInfo info, std::size_t offset,
                                       bool big_endian, bool exact);
/// A gzip or zlib stream (NRRD/NIfTI/MetaImage compressed data) starting at byte `offset` of the
/// file, whose decompressed bytes are `skip` bytes to ignore, then X*Y*Z samples.
std::unique_ptr<VolumeSource> open_gzip_raw(const std::filesystem::path& path, VolumeInfo info, std::size_t offset,
                                            std::size_t skip, bool big_endian);

/// ASCII lower case, for extensions and header keys.
inline std::string lower_case(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}
inline bool ends_with(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// The text header of NRRD and MetaImage: lines up to a blank line (NRRD) or a terminating key.
struct HeaderLine {
    std::string key;
    std::string value;
    std::size_t line = 0;  ///< 1-based line number, for messages
};
/// Splits "key<sep>value" with both trimmed; false if `sep` is missing.
bool split_header_line(const std::string& text, char separator, std::string& key, std::string& value);
/// Parses whitespace-separated numbers of `field`; throws FormatError naming file and field.
std::vector<double> parse_numbers(const std::string& value, const std::string& field, const std::string& file);

/// Parses one integer of `field` in [min, max]; throws FormatError naming file, field, the text
/// and the range (a header's skips and sizes, never trusted).
long long parse_integer(const std::string& value, const std::string& field, const std::string& file, long long min,
                        long long max);

std::unique_ptr<VolumeSource> open_nrrd(const std::filesystem::path& path, const OpenOptions& options);
std::unique_ptr<VolumeSource> open_nifti(const std::filesystem::path& path, const OpenOptions& options);
std::unique_ptr<VolumeSource> open_metaimage(const std::filesystem::path& path, const OpenOptions& options);

/// A headerless ZFP stream, NAME_XxYxZ_floatP.zfp (zfp_stream.cpp).
std::unique_ptr<VolumeSource> open_zfp_stream(const std::filesystem::path& path, const OpenOptions& options);

/// A multi-page TIFF file (one page per z slice).
std::unique_ptr<VolumeSource> open_tiff(const std::filesystem::path& path, const OpenOptions& options);
/// A stack of single-slice TIFF files, in the given order (slice z = files[z]).
std::unique_ptr<VolumeSource> open_tiff_stack(std::vector<std::filesystem::path> files, const OpenOptions& options);
/// An HDF5 dataset of rank 3 (C order z, y, x as HDF5 stores it), read by hyperslabs.
std::unique_ptr<VolumeSource> open_hdf5(const std::filesystem::path& file, const std::string& dataset,
                                        const OpenOptions& options);

std::unique_ptr<VolumeSink> create_raw(const std::filesystem::path& path, const VolumeInfo& info);
std::unique_ptr<VolumeSink> create_nrrd(const std::filesystem::path& path, const VolumeInfo& info, bool detached);
/// A multi-page TIFF file, one page per slice, of the sink's dtype (u8, i8, u16, i16, u32, i32,
/// f32, f64 as libtiff sample formats).
std::unique_ptr<VolumeSink> create_tiff(const std::filesystem::path& path, const VolumeInfo& info);

}  // namespace tamr::detail
