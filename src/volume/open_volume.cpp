#include "tamr/volume/open_volume.hpp"

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "formats.hpp"
#include "tamr/volume/synthetic.hpp"
#include "tamr/core/error.hpp"

namespace tamr {

namespace {



bool is_tiff(const std::filesystem::path& p) {
    const std::string e = detail::lower_case(p.extension().string());
    return e == ".tif" || e == ".tiff";
}

// A pattern is always explicit, "stack:<dir>/<name>", so no ordinary file name is ever read
// as one (a '%' or '*' in a real name is just a character). The file-name part holds either one
// '*' (every file of the directory that matches, sorted) or one numbering field %d or %0Nd
// (N <= 9; files numbered from 0, or else from 1, while they exist); "%%" is a literal '%'.
constexpr const char* kStackPrefix = "stack:";

std::vector<std::filesystem::path> glob_files(const std::filesystem::path& dir, const std::string& name,
                                              const std::string& spec) {
    const std::size_t star = name.find('*');
    if (name.find('*', star + 1) != std::string::npos) throw InvalidArgument(spec + ": a pattern has one '*'");
    const std::string prefix = name.substr(0, star), suffix = name.substr(star + 1);
    std::vector<std::filesystem::path> files;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
        const std::string f = entry.path().filename().string();
        if (f.size() >= prefix.size() + suffix.size() && f.rfind(prefix, 0) == 0 && detail::ends_with(f, suffix))
            files.push_back(entry.path());
    }
    if (ec) throw IoError(spec + ": cannot list " + dir.string() + ": " + ec.message());
    std::sort(files.begin(), files.end());
    return files;
}

// "slice_%04d.tif" -> prefix "slice_", width 4, suffix ".tif"; parsed here, never handed to printf.
struct NumberedName {
    std::string prefix, suffix;
    std::size_t width = 0;
    std::string name(std::size_t i) const {
        std::string digits = std::to_string(i);
        if (digits.size() < width) digits.insert(0, width - digits.size(), '0');
        return prefix + digits + suffix;
    }
};

NumberedName parse_numbered_name(const std::string& name, const std::string& spec) {
    NumberedName parsed;
    bool field_seen = false;
    std::string* out = &parsed.prefix;
    for (std::size_t i = 0; i < name.size(); ++i) {
        if (name[i] != '%') {
            *out += name[i];
            continue;
        }
        if (i + 1 < name.size() && name[i + 1] == '%') {
            *out += '%';
            ++i;
            continue;
        }
        std::size_t j = i + 1, width = 0;
        if (j < name.size() && name[j] == '0') {
            ++j;
            if (j < name.size() && name[j] >= '1' && name[j] <= '9') width = static_cast<std::size_t>(name[j++] - '0');
            else j = name.size();  // "%0" alone is malformed
        }
        if (j >= name.size() || name[j] != 'd' || field_seen)
            throw InvalidArgument(spec + ": a numbered pattern has one field %d or %0Nd (N from 1 to 9); write a "
                                         "literal '%' as %%");
        field_seen = true;
        parsed.width = width;
        out = &parsed.suffix;
        i = j;
    }
    if (!field_seen) throw InvalidArgument(spec + ": no '*' and no %d field in the pattern");
    return parsed;
}

std::vector<std::filesystem::path> numbered_files(const std::filesystem::path& dir, const NumberedName& pattern) {
    std::vector<std::filesystem::path> files;
    for (std::size_t start : {0, 1}) {
        for (std::size_t i = start;; ++i) {
            std::filesystem::path file = dir / pattern.name(i);
            std::error_code ec;
            if (!std::filesystem::is_regular_file(file, ec)) break;
            files.push_back(std::move(file));
        }
        if (!files.empty()) break;
    }
    return files;
}

std::vector<std::filesystem::path> pattern_files(const std::string& spec) {
    const std::filesystem::path pattern = spec.substr(std::string(kStackPrefix).size());
    const std::string name = pattern.filename().string();
    const std::filesystem::path dir = pattern.has_parent_path() ? pattern.parent_path() : ".";
    if (name.empty()) throw InvalidArgument(spec + ": expected stack:DIR/NAME_*.tif or stack:DIR/NAME_%04d.tif");
    if (std::filesystem::path(dir).string().find('*') != std::string::npos)
        throw InvalidArgument(spec + ": only the file name of a pattern may hold '*'");
    auto files = name.find('*') != std::string::npos ? glob_files(dir, name, spec)
                                                     : numbered_files(dir, parse_numbered_name(name, spec));
    if (files.empty()) throw NotFound(spec + ": no files match");
    return files;
}

}  // namespace

namespace {

// "synthetic:<dental|marschner-lobb|procedural>:X,Y,Z" with default parameters.
std::unique_ptr<VolumeSource> open_synthetic(const std::string& spec) {
    const std::size_t colon = spec.find(':', 10);
    if (colon == std::string::npos) throw InvalidArgument(spec + ": expected synthetic:<generator>:X,Y,Z");
    const std::string generator = spec.substr(10, colon - 10);
    Dims3 dims{};
    std::size_t at = colon + 1;
    for (std::size_t n = 0; n < 3; ++n) {
        std::size_t used = 0;
        try {
            dims[n] = std::stoull(spec.substr(at), &used);
        } catch (const std::exception&) {
            throw InvalidArgument(spec + ": dims must be X,Y,Z");
        }
        at += used + 1;
    }
    check_dims(dims, DType::f32, spec);
    if (generator == "dental") return make_dental_source(dims);
    if (generator == "marschner-lobb") return make_marschner_lobb_source(dims);
    if (generator == "procedural") return make_procedural_source(dims);
    throw InvalidArgument(spec + ": unknown generator '" + generator + "' (dental, marschner-lobb, procedural)");
}

}  // namespace

std::unique_ptr<VolumeSource> open_volume(const std::string& spec, const OpenOptions& options) {
    std::unique_ptr<VolumeSource> source;
    const std::string lowered = detail::lower_case(spec);
    // A name that exists is always that file, whatever characters it holds.
    std::error_code exists_error;
    const bool exists = std::filesystem::exists(spec, exists_error);
    if (lowered.rfind("synthetic:", 0) == 0 && !exists) {
        source = open_synthetic(spec);
        source->set_nonfinite(options.nonfinite);
        return source;
    }
    std::size_t h5 = std::string::npos;
    for (const char* ext : {".h5:", ".hdf5:", ".he5:"})
        if (const auto at = lowered.find(ext); at != std::string::npos) h5 = at + std::string(ext).size() - 1;
    if (h5 != std::string::npos && !exists) {
        const std::filesystem::path file = spec.substr(0, h5);
        if (!std::filesystem::exists(file)) throw NotFound("cannot open " + file.string() + ": no such file");
        source = detail::open_hdf5(file, spec.substr(h5 + 1), options);
    } else if (detail::ends_with(lowered, ".h5") || detail::ends_with(lowered, ".hdf5")) {
        throw InvalidArgument(spec + ": name the HDF5 dataset as FILE.h5:/path/to/dataset");
    } else if (lowered.rfind(kStackPrefix, 0) == 0 && !exists) {
        source = detail::open_tiff_stack(pattern_files(spec), options);
    } else {
        const std::filesystem::path path(spec);
        std::error_code ec;
        const auto status = std::filesystem::status(path, ec);
        if (ec || !std::filesystem::exists(status)) throw NotFound("cannot open " + spec + ": no such file or directory");
        if (std::filesystem::is_directory(status)) {
            std::vector<std::filesystem::path> files;
            for (const auto& entry : std::filesystem::directory_iterator(path))
                if (entry.is_regular_file() && is_tiff(entry.path())) files.push_back(entry.path());
            if (files.empty()) throw FormatError(spec + ": directory holds no .tif/.tiff slices");
            std::sort(files.begin(), files.end());
            source = detail::open_tiff_stack(std::move(files), options);
        } else if (detail::ends_with(lowered, ".nrrd") || detail::ends_with(lowered, ".nhdr")) {
            source = detail::open_nrrd(path, options);
        } else if (detail::ends_with(lowered, ".nii") || detail::ends_with(lowered, ".nii.gz") || detail::ends_with(lowered, ".hdr")) {
            source = detail::open_nifti(path, options);
        } else if (detail::ends_with(lowered, ".mha") || detail::ends_with(lowered, ".mhd")) {
            source = detail::open_metaimage(path, options);
        } else if (is_tiff(path)) {
            source = detail::open_tiff(path, options);
        } else if (detail::ends_with(lowered, ".tamr")) {
            // Valid containers never get here (the commands open them first).
            throw FormatError(spec + ": not a tamr container (bad magic or an empty header)");
        } else if (detail::ends_with(lowered, ".zfp")) {
            source = detail::open_zfp_stream(path, options);
        } else {
            if (!options.dims || !options.dtype)
                throw InvalidArgument(spec + ": a raw volume needs --dims X,Y,Z and --type (or use a format with a header: "
                                             ".nrrd .nhdr .nii .nii.gz .mha .mhd .tif .h5:/dataset .zfp)");
            VolumeInfo info;
            info.dims = *options.dims;
            info.dtype = *options.dtype;
            info.format = "raw";
            check_dims(info.dims, info.dtype, spec);
            source = detail::open_raw(path, info, options.header_bytes, options.big_endian, true);
        }
    }
    source->set_nonfinite(options.nonfinite);
    return source;
}

std::unique_ptr<VolumeSink> create_volume(const std::filesystem::path& path, const VolumeInfo& info) {
    const std::string e = detail::lower_case(path.extension().string());
    if (e == ".raw") return detail::create_raw(path, info);
    if (e == ".nrrd") return detail::create_nrrd(path, info, false);
    if (e == ".nhdr") return detail::create_nrrd(path, info, true);
    if (e == ".tif" || e == ".tiff") return detail::create_tiff(path, info);
    throw InvalidArgument(path.string() + ": cannot write '" + e + "' files (choose .raw, .nrrd, .nhdr or .tif)");
}

}  // namespace tamr
