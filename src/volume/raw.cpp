#include "tamr/volume/raw.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {

static_assert(std::endian::native == std::endian::little, "raw I/O assumes a little-endian host");

namespace {

template <class S>
void decode(const unsigned char* bytes, std::size_t count, float* out) {
    for (std::size_t i = 0; i < count; ++i) {
        S sample;
        std::memcpy(&sample, bytes + i * sizeof(S), sizeof(S));
        out[i] = static_cast<float>(sample);
    }
}

template <class S>
void encode(const float* in, std::size_t count, unsigned char* bytes) {
    for (std::size_t i = 0; i < count; ++i) {
        S sample;
        if constexpr (std::is_floating_point_v<S>) {
            sample = static_cast<S>(in[i]);
        } else {
            const double lo = static_cast<double>(std::numeric_limits<S>::lowest());
            const double hi = static_cast<double>(std::numeric_limits<S>::max());
            const double v = std::isnan(in[i]) ? 0.0 : std::nearbyint(static_cast<double>(in[i]));
            sample = static_cast<S>(std::clamp(v, lo, hi));
        }
        std::memcpy(bytes + i * sizeof(S), &sample, sizeof(S));
    }
}

template <class F>
void dispatch(DType type, F&& f) {
    switch (type) {
        case DType::u8: return f(std::uint8_t{});
        case DType::i8: return f(std::int8_t{});
        case DType::u16: return f(std::uint16_t{});
        case DType::i16: return f(std::int16_t{});
        case DType::u32: return f(std::uint32_t{});
        case DType::i32: return f(std::int32_t{});
        case DType::f32: return f(float{});
        case DType::f64: return f(double{});
    }
}

}  // namespace

Tensor<float> read_raw(const std::filesystem::path& path, const Shape& dims, DType type,
                       std::size_t header_bytes) {
    if (dims.order() == 0) throw InvalidArgument("raw volume: dims are missing");
    for (std::size_t n = 0; n < dims.order(); ++n)
        if (dims[n] == 0)
            throw InvalidArgument("raw volume: dim " + std::to_string(n + 1) + " is zero (dims " +
                                  dims.to_string() + ")");
    std::error_code ec;
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) throw IoError("cannot read " + path.string() + ": " + ec.message());
    const std::size_t expected = header_bytes + dims.numel() * dtype_size(type);
    if (size != expected)
        throw FormatError(path.string() + " has " + std::to_string(size) + " bytes, but dims " +
                          dims.to_string() + " of " + std::string(dtype_name(type)) +
                          (header_bytes ? " after a " + std::to_string(header_bytes) + "-byte header" : "") +
                          " need " + std::to_string(expected));
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError("cannot open " + path.string());
    in.seekg(static_cast<std::streamoff>(header_bytes));
    Tensor<float> volume(dims);
    // Read in chunks so the staging buffer stays small for large files.
    constexpr std::size_t kChunkSamples = std::size_t{1} << 22;
    std::vector<unsigned char> buffer;
    const std::size_t sample = dtype_size(type);
    for (std::size_t done = 0; done < volume.numel();) {
        const std::size_t count = std::min(kChunkSamples, volume.numel() - done);
        buffer.resize(count * sample);
        in.read(reinterpret_cast<char*>(buffer.data()), static_cast<std::streamsize>(buffer.size()));
        if (!in) throw IoError("read error in " + path.string() + " at sample " + std::to_string(done));
        dispatch(type, [&](auto tag) { decode<decltype(tag)>(buffer.data(), count, volume.data() + done); });
        done += count;
    }
    return volume;
}

void write_raw(const std::filesystem::path& path, TensorView<const float> volume, DType type) {
    Tensor<float> dense;
    if (!volume.is_contiguous()) {
        dense = Tensor<float>::from(volume);
        volume = dense.view();
    }
    std::filesystem::path temporary = path;
    temporary += ".partial";
    {
        std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
        if (!out) throw IoError("cannot create " + temporary.string());
        constexpr std::size_t kChunkSamples = std::size_t{1} << 22;
        std::vector<unsigned char> buffer;
        const std::size_t sample = dtype_size(type);
        for (std::size_t done = 0; done < volume.numel();) {
            const std::size_t count = std::min(kChunkSamples, volume.numel() - done);
            buffer.resize(count * sample);
            dispatch(type, [&](auto tag) { encode<decltype(tag)>(volume.data() + done, count, buffer.data()); });
            out.write(reinterpret_cast<const char*>(buffer.data()), static_cast<std::streamsize>(buffer.size()));
            done += count;
        }
        out.flush();
        if (!out) {
            std::error_code ignored;
            std::filesystem::remove(temporary, ignored);
            throw IoError("cannot write " + temporary.string() + " (disk full?)");
        }
    }
    std::error_code ec;
    std::filesystem::rename(temporary, path, ec);
    if (ec) throw IoError("cannot rename " + temporary.string() + " to " + path.string() + ": " + ec.message());
}

template <class T>
ValueRange value_range(TensorView<const T> volume) {
    if (volume.empty()) return {};
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    volume.for_each([&](const T& x) {
        lo = std::min(lo, static_cast<double>(x));
        hi = std::max(hi, static_cast<double>(x));
    });
    return {lo, hi};
}

template ValueRange value_range(TensorView<const float>);
template ValueRange value_range(TensorView<const double>);

}  // namespace tamr
