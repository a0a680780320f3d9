// Headerless ZFP streams (the Open SciVis copies in ../shared/data/scivis-zfp): float32 values
// at fixed precision, dims and precision only in the file name, NAME_XxYxZ_floatP.zfp (as
// written by `zfp -f -3 X Y Z -p P`). Decoded once into memory at open, as zfp's own tool does:
// a fixed-precision stream has no random access.
#include <zfp.h>

#include <cstring>
#include <fstream>
#include <regex>

#include "formats.hpp"
#include "tamr/core/error.hpp"

namespace tamr::detail {

namespace {

class DecodedSource final : public VolumeSource {
public:
    DecodedSource(VolumeInfo info, std::string name, std::vector<float> values)
        : VolumeSource(std::move(info), std::move(name)), values_(std::move(values)) {}

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        const std::size_t slice = info_.dims[0] * info_.dims[1];
        std::memcpy(out, values_.data() + z0 * slice, depth * slice * sizeof(float));
    }

private:
    std::vector<float> values_;
};

}  // namespace

std::unique_ptr<VolumeSource> open_zfp_stream(const std::filesystem::path& path, const OpenOptions& options) {
    const std::string name = path.filename().string();
    static const std::regex pattern(R"(.*_(\d+)x(\d+)x(\d+)_float(\d+)\.zfp)", std::regex::icase);
    std::smatch m;
    if (!std::regex_match(name, m, pattern))
        throw InvalidArgument(path.string() + ": a headerless ZFP stream needs its dims and precision in the name, "
                                              "NAME_XxYxZ_floatP.zfp (float32 values, zfp -p P)");
    Dims3 dims{std::stoul(m[1]), std::stoul(m[2]), std::stoul(m[3])};
    const unsigned precision = static_cast<unsigned>(std::stoul(m[4]));
    if (options.dims) dims = *options.dims;
    if (precision < 1 || precision > 64 || dims[0] == 0 || dims[1] == 0 || dims[2] == 0)
        throw FormatError(path.string() + ": dims and precision in the name must be positive (precision <= 64)");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot open " + path.string());
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<float> values(dims[0] * dims[1] * dims[2]);
    zfp_field* field = zfp_field_3d(values.data(), zfp_type_float, dims[0], dims[1], dims[2]);
    zfp_stream* stream = zfp_stream_open(nullptr);
    zfp_stream_set_precision(stream, precision);
    bitstream* bits = stream_open(bytes.data(), bytes.size());
    zfp_stream_set_bit_stream(stream, bits);
    zfp_stream_rewind(stream);
    // Too few bytes for the dims and precision: zfp reads zeros past the end, so check the size
    // it consumed.
    const std::size_t used = zfp_decompress(stream, field);
    stream_close(bits);
    zfp_stream_close(stream);
    zfp_field_free(field);
    if (used == 0 || used > bytes.size())
        throw FormatError(path.string() + ": the stream is shorter than " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) +
                          "x" + std::to_string(dims[2]) + " values at precision " + std::to_string(precision) + " need");
    VolumeInfo info;
    info.dims = dims;
    info.dtype = DType::f32;
    info.format = "zfp";
    return std::make_unique<DecodedSource>(info, name, std::move(values));
}

}  // namespace tamr::detail
