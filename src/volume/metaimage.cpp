// MetaImage (ITK's MetaIO): "Key = Value" text lines ending with ElementDataFile; the samples
// follow in the same file (.mha, ElementDataFile = LOCAL) or in a named file (.mhd).

#include <cmath>
#include <fstream>
#include <map>
#include <string>

#include "formats.hpp"
#include "tamr/core/error.hpp"

namespace tamr::detail {

namespace {

DType met_type(const std::string& value, const std::string& file) {
    static const std::map<std::string, DType> kTypes = {
        {"MET_CHAR", DType::i8},   {"MET_UCHAR", DType::u8},  {"MET_SHORT", DType::i16},
        {"MET_USHORT", DType::u16}, {"MET_INT", DType::i32},  {"MET_UINT", DType::u32},
        {"MET_LONG", DType::i32},  {"MET_ULONG", DType::u32}, {"MET_FLOAT", DType::f32},
        {"MET_DOUBLE", DType::f64},
    };
    const auto it = kTypes.find(value);
    if (it == kTypes.end())
        throw FormatError(file + ": MetaImage ElementType '" + value + "' is not supported");
    return it->second;
}

bool truthy(const std::string& v) { return v == "True" || v == "true" || v == "TRUE" || v == "1"; }

}  // namespace

std::unique_ptr<VolumeSource> open_metaimage(const std::filesystem::path& path, const OpenOptions& options) {
    (void)options;
    const std::string file = path.string();
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot open " + file);
    std::map<std::string, std::string> fields;
    std::string line;
    std::size_t number = 0;
    bool terminated = false;
    while (std::getline(in, line)) {
        ++number;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.empty()) continue;
        std::string key, value;
        if (!split_header_line(line, '=', key, value))
            throw FormatError(file + ": header line " + std::to_string(number) + " '" + line.substr(0, 60) +
                              "' is not 'Key = Value'");
        fields[key] = value;
        if (key == "ElementDataFile") {
            terminated = true;
            break;
        }
        if (number > 200) break;
    }
    if (!terminated) throw FormatError(file + ": MetaImage header has no ElementDataFile line");
    auto required = [&](const std::string& name) -> const std::string& {
        const auto it = fields.find(name);
        if (it == fields.end()) throw FormatError(file + ": MetaImage header has no " + name);
        return it->second;
    };
    auto field = [&](const std::string& name) -> const std::string* {
        const auto it = fields.find(name);
        return it == fields.end() ? nullptr : &it->second;
    };
    VolumeInfo info;
    info.format = "metaimage";
    const auto ndims = parse_numbers(required("NDims"), "NDims", file);
    const auto sizes = parse_numbers(required("DimSize"), "DimSize", file);
    if (ndims.size() != 1 || (ndims[0] != 2 && ndims[0] != 3) || sizes.size() != static_cast<std::size_t>(ndims[0]))
        throw FormatError(file + ": MetaImage NDims " + required("NDims") + " with DimSize '" + required("DimSize") +
                          "' is not a 2D or 3D volume");
    for (std::size_t n = 0; n < 3; ++n) {
        const double v = n < sizes.size() ? sizes[n] : 1.0;
        if (!(v >= 1) || v != std::floor(v)) throw FormatError(file + ": MetaImage DimSize '" + required("DimSize") + "'");
        info.dims[n] = static_cast<std::size_t>(v);
    }
    info.dtype = met_type(required("ElementType"), file);
    if (const std::string* c = field("ElementNumberOfChannels"); c && *c != "1")
        throw FormatError(file + ": MetaImage has " + *c + " channels; only scalar volumes are read");
    const std::string* spacing = field("ElementSpacing") ? field("ElementSpacing") : field("ElementSize");
    if (spacing) {
        const auto v = parse_numbers(*spacing, "ElementSpacing", file);
        for (std::size_t n = 0; n < 3 && n < v.size(); ++n)
            if (std::isfinite(v[n]) && v[n] != 0) info.spacing[n] = std::abs(v[n]);
    }
    check_dims(info.dims, info.dtype, file);
    const std::string* msb = field("BinaryDataByteOrderMSB") ? field("BinaryDataByteOrderMSB") : field("ElementByteOrderMSB");
    const bool big_endian = msb && truthy(*msb);
    if (const std::string* binary = field("BinaryData"); binary && !truthy(*binary))
        throw FormatError(file + ": MetaImage ASCII data (BinaryData = False) is not supported");
    const bool compressed = field("CompressedData") && truthy(*field("CompressedData"));
    const std::string& data_file = required("ElementDataFile");
    std::filesystem::path data_path = path;
    std::size_t offset = 0;
    if (data_file == "LOCAL" || data_file == "Local" || data_file == "local") {
        offset = static_cast<std::size_t>(in.tellg());
    } else {
        if (data_file.rfind("LIST", 0) == 0 || data_file.find('%') != std::string::npos)
            throw FormatError(file + ": MetaImage slice file lists are not supported");
        data_path = std::filesystem::path(data_file);
        if (data_path.is_relative()) data_path = path.parent_path() / data_path;
        if (!std::filesystem::exists(data_path))
            throw NotFound(file + ": its data file " + data_path.string() + " does not exist");
    }
    if (const std::string* h = field("HeaderSize")) {
        std::error_code size_error;
        const auto data_size = static_cast<long long>(std::filesystem::file_size(data_path, size_error));
        if (size_error) throw IoError("cannot read the size of " + data_path.string() + ": " + size_error.message());
        const long long skip = parse_integer(*h, "HeaderSize", file, -1, data_size);
        if (skip == -1 && !compressed) {
            const auto size = std::filesystem::file_size(data_path);
            if (size < info.bytes())
                throw FormatError(data_path.string() + " has " + std::to_string(size) + " bytes, dims need " +
                                  std::to_string(info.bytes()));
            offset = static_cast<std::size_t>(size - info.bytes());
        } else if (skip > 0) {
            offset += static_cast<std::size_t>(skip);
        }
    }
    if (compressed) return open_gzip_raw(data_path, info, offset, 0, big_endian);
    return open_raw(data_path, info, offset, big_endian, false);
}

}  // namespace tamr::detail
