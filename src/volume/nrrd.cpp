// NRRD (teem.sourceforge.net/nrrd/format.html): a text header of "field: value" lines, then the
// samples attached after a blank line or in a detached data file; raw or gzip encoding.

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>

#include "formats.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/core/version.hpp"

namespace tamr::detail {

namespace {


DType nrrd_type(const std::string& value, const std::string& file) {
    static const std::map<std::string, DType> kTypes = {
        {"signed char", DType::i8},       {"int8", DType::i8},         {"int8_t", DType::i8},
        {"uchar", DType::u8},             {"unsigned char", DType::u8}, {"uint8", DType::u8},
        {"uint8_t", DType::u8},           {"short", DType::i16},        {"short int", DType::i16},
        {"signed short", DType::i16},     {"signed short int", DType::i16}, {"int16", DType::i16},
        {"int16_t", DType::i16},          {"ushort", DType::u16},       {"unsigned short", DType::u16},
        {"unsigned short int", DType::u16}, {"uint16", DType::u16},     {"uint16_t", DType::u16},
        {"int", DType::i32},              {"signed int", DType::i32},   {"int32", DType::i32},
        {"int32_t", DType::i32},          {"uint", DType::u32},         {"unsigned int", DType::u32},
        {"uint32", DType::u32},           {"uint32_t", DType::u32},     {"float", DType::f32},
        {"double", DType::f64},
    };
    const auto it = kTypes.find(lower_case(value));
    if (it == kTypes.end())
        throw FormatError(file + ": NRRD type '" + value +
                          "' is not supported (8, 16, 32-bit integers, float, double)");
    return it->second;
}

const char* nrrd_type_name(DType type) {
    switch (type) {
        case DType::u8: return "uint8";
        case DType::i8: return "int8";
        case DType::u16: return "uint16";
        case DType::i16: return "int16";
        case DType::u32: return "uint32";
        case DType::i32: return "int32";
        case DType::f32: return "float";
        case DType::f64: return "double";
    }
    return "float";
}

}  // namespace

std::unique_ptr<VolumeSource> open_nrrd(const std::filesystem::path& path, const OpenOptions& options) {
    const std::string file = path.string();
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot open " + file);
    std::string line;
    if (!std::getline(in, line) || line.rfind("NRRD000", 0) != 0)
        throw FormatError(file + ": not a NRRD file (the first line must be NRRD000x)");
    std::map<std::string, std::string> fields;
    std::size_t number = 1;
    bool blank_seen = false;
    while (std::getline(in, line)) {
        ++number;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) {
            blank_seen = true;
            break;
        }
        if (line[0] == '#') continue;
        std::string key, value;
        if (line.find(":=") != std::string::npos) continue;  // key/value pairs: not needed
        if (!split_header_line(line, ':', key, value))
            throw FormatError(file + ": header line " + std::to_string(number) + " '" + line + "' is not 'field: value'");
        fields[lower_case(key)] = value;
    }
    auto field = [&](const std::string& name) -> const std::string* {
        const auto it = fields.find(name);
        return it == fields.end() ? nullptr : &it->second;
    };
    auto required = [&](const std::string& name) -> const std::string& {
        const std::string* v = field(name);
        if (!v) throw FormatError(file + ": NRRD header has no '" + name + "' field");
        return *v;
    };
    VolumeInfo info;
    info.format = "nrrd";
    info.dtype = nrrd_type(required("type"), file);
    const auto dimension = parse_numbers(required("dimension"), "dimension", file);
    const auto sizes = parse_numbers(required("sizes"), "sizes", file);
    if (dimension.size() != 1 || sizes.size() != static_cast<std::size_t>(dimension[0]))
        throw FormatError(file + ": 'sizes' has " + std::to_string(sizes.size()) + " entries for dimension " +
                          required("dimension"));
    // Volumes are 3D; 2D images are one slice; a leading axis of size 1 is dropped.
    std::vector<double> axes = sizes;
    std::size_t first_axis = 0;
    if (axes.size() == 4 && axes[0] == 1) first_axis = 1;
    if (axes.size() - first_axis < 2 || axes.size() - first_axis > 3)
        throw FormatError(file + ": NRRD dimension " + required("dimension") + " is not a 2D or 3D scalar volume");
    for (std::size_t n = 0; n < 3; ++n) {
        const std::size_t a = first_axis + n;
        const double v = a < axes.size() ? axes[a] : 1.0;
        if (!(v >= 1) || v != std::floor(v) || v > 1e12)
            throw FormatError(file + ": NRRD size '" + required("sizes") + "' is not a positive integer");
        info.dims[n] = static_cast<std::size_t>(v);
    }
    check_dims(info.dims, info.dtype, file);
    if (const std::string* s = field("spacings")) {
        const auto v = parse_numbers(*s, "spacings", file);
        for (std::size_t n = 0; n < 3 && first_axis + n < v.size(); ++n)
            if (std::isfinite(v[first_axis + n]) && v[first_axis + n] != 0) info.spacing[n] = std::abs(v[first_axis + n]);
    } else if (const std::string* d = field("space directions")) {
        // "(a,b,c) (d,e,f) (g,h,i)": the spacing of an axis is the length of its vector.
        std::size_t axis = 0, at = 0;
        while (axis < 3 && (at = d->find('(', at)) != std::string::npos) {
            const std::size_t end = d->find(')', at);
            if (end == std::string::npos) break;
            std::string vec = d->substr(at + 1, end - at - 1);
            for (char& c : vec)
                if (c == ',') c = ' ';
            const auto v = parse_numbers(vec, "space directions", file);
            double length = 0;
            for (double x : v) length += x * x;
            if (length > 0 && std::isfinite(length)) info.spacing[axis] = std::sqrt(length);
            ++axis;
            at = end + 1;
        }
    }
    const std::string encoding = lower_case(field("encoding") ? *field("encoding") : std::string("raw"));
    const bool big_endian = field("endian") && lower_case(*field("endian")) == "big";
    const std::string* data_file = field("data file") ? field("data file") : field("datafile");
    std::filesystem::path data_path = path;
    std::size_t offset = 0;
    if (data_file) {
        if (data_file->rfind("LIST", 0) == 0 || data_file->find('%') != std::string::npos)
            throw FormatError(file + ": NRRD data file lists are not supported ('" + *data_file + "')");
        data_path = std::filesystem::path(*data_file);
        if (data_path.is_relative()) data_path = path.parent_path() / data_path;
        if (!std::filesystem::exists(data_path))
            throw NotFound(file + ": its data file " + data_path.string() + " does not exist");
    } else {
        if (!blank_seen) throw FormatError(file + ": NRRD header has no data file and no blank line before data");
        offset = static_cast<std::size_t>(in.tellg());
    }
    // Skips are bounded by what the data file can hold: a skip past its end is an error, never a
    // long loop.
    std::error_code size_error;
    const auto data_size = static_cast<long long>(std::filesystem::file_size(data_path, size_error));
    if (size_error) throw IoError("cannot read the size of " + data_path.string() + ": " + size_error.message());
    const bool gzip = encoding == "gzip" || encoding == "gz";
    long long byte_skip = 0;
    if (const std::string* s = field("byte skip"))
        byte_skip = parse_integer(*s, "byte skip", file, -1, gzip ? (1LL << 40) : data_size);
    if (const std::string* s = field("line skip")) {
        const long long lines = parse_integer(*s, "line skip", file, 0, data_size);
        // Lines of the data file to skip before the samples.
        std::ifstream data(data_path, std::ios::binary);
        data.seekg(static_cast<std::streamoff>(offset));
        for (long long i = 0; i < lines; ++i)
            if (!std::getline(data, line))
                throw FormatError(file + ": line skip " + *s + " passes the end of " + data_path.string() + " after " +
                                  std::to_string(i) + " lines");
        const auto at = data.tellg();
        if (at < 0) throw FormatError(file + ": line skip " + *s + " leaves no samples in " + data_path.string());
        offset = static_cast<std::size_t>(at);
    }
    (void)options;
    if (encoding == "raw") {
        if (byte_skip == -1) {
            // The samples are the last bytes of the file.
            const auto size = std::filesystem::file_size(data_path);
            if (size < info.bytes())
                throw FormatError(data_path.string() + " has " + std::to_string(size) + " bytes, dims need " +
                                  std::to_string(info.bytes()));
            return open_raw(data_path, info, static_cast<std::size_t>(size - info.bytes()), big_endian, true);
        }
        if (byte_skip < 0) throw FormatError(file + ": byte skip " + std::to_string(byte_skip) + " is invalid");
        return open_raw(data_path, info, offset + static_cast<std::size_t>(byte_skip), big_endian, false);
    }
    if (encoding == "gzip" || encoding == "gz") {
        if (byte_skip < 0) throw FormatError(file + ": byte skip -1 is not valid with gzip encoding");
        return open_gzip_raw(data_path, info, offset, static_cast<std::size_t>(byte_skip), big_endian);
    }
    throw FormatError(file + ": NRRD encoding '" + encoding + "' is not supported (raw, gzip)");
}

namespace {

class NrrdSink final : public VolumeSink {
public:
    NrrdSink(const std::filesystem::path& path, const VolumeInfo& info, bool detached) : VolumeSink(info, path) {
        const std::filesystem::path header_tmp = reserve_temporary_file(path);
        std::string header = "NRRD0004\n# written by tamr " + std::string(kVersion) + "\n";
        header += "type: " + std::string(nrrd_type_name(info.dtype)) + "\ndimension: 3\n";
        header += "sizes: " + std::to_string(info.dims[0]) + " " + std::to_string(info.dims[1]) + " " +
                  std::to_string(info.dims[2]) + "\n";
        char spacing[128];
        std::snprintf(spacing, sizeof spacing, "spacings: %.17g %.17g %.17g\n", info.spacing[0], info.spacing[1],
                      info.spacing[2]);
        header += spacing;
        header += "encoding: raw\n";
        if (dtype_size(info.dtype) > 1) header += "endian: little\n";
        if (detached) {
            std::filesystem::path data = path;
            data.replace_extension(".raw");
            header += "data file: " + data.filename().string() + "\n";
            const std::filesystem::path data_tmp = reserve_temporary_file(data);
            write_file(header_tmp, header);
            data_ = std::fopen(data_tmp.c_str(), "wb");
            if (!data_) throw IoError("cannot create " + data_tmp.string());
            add_output(data_tmp, data);
            add_output(header_tmp, path);
            data_index_ = 0;
        } else {
            header += "\n";
            data_ = std::fopen(header_tmp.c_str(), "wb");
            if (!data_ || std::fwrite(header.data(), 1, header.size(), data_) != header.size())
                throw IoError("cannot create " + header_tmp.string());
            add_output(header_tmp, path);
            data_index_ = 0;
        }
    }
    ~NrrdSink() override {
        if (data_) std::fclose(data_);
    }

protected:
    void do_write_slab(std::size_t, std::size_t, std::span<const unsigned char> bytes) override {
        if (std::fwrite(bytes.data(), 1, bytes.size(), data_) != bytes.size())
            throw IoError("cannot write " + temporary_path(data_index_).string() + " (disk full?)");
    }
    void do_finish() override {
        if (std::fflush(data_) != 0 || ::fsync(fileno(data_)) != 0)
            throw IoError("cannot flush " + temporary_path(data_index_).string());
        std::fclose(data_);
        data_ = nullptr;
    }

private:
    static void write_file(const std::filesystem::path& p, const std::string& text) {
        std::FILE* f = std::fopen(p.c_str(), "wb");
        if (!f) throw IoError("cannot create " + p.string());
        const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0 &&
                        ::fsync(fileno(f)) == 0;
        std::fclose(f);
        if (!ok) throw IoError("cannot write " + p.string());
    }
    std::FILE* data_ = nullptr;
    std::size_t data_index_ = 0;
};

}  // namespace

std::unique_ptr<VolumeSink> create_nrrd(const std::filesystem::path& path, const VolumeInfo& info, bool detached) {
    return std::make_unique<NrrdSink>(path, info, detached);
}

}  // namespace tamr::detail
