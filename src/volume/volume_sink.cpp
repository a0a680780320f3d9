#include "tamr/volume/volume_sink.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>

#include "tamr/core/error.hpp"

namespace tamr {

static_assert(std::endian::native == std::endian::little, "tamr volume I/O assumes a little-endian host");

namespace {

template <class S>
void encode_as(std::span<const float> in, unsigned char* out) {
    for (std::size_t i = 0; i < in.size(); ++i) {
        S sample;
        if constexpr (std::is_floating_point_v<S>) {
            sample = static_cast<S>(in[i]);
        } else {
            const double lo = static_cast<double>(std::numeric_limits<S>::lowest());
            const double hi = static_cast<double>(std::numeric_limits<S>::max());
            const double v = std::isnan(in[i]) ? 0.0 : std::nearbyint(static_cast<double>(in[i]));
            sample = static_cast<S>(std::clamp(v, lo, hi));
        }
        std::memcpy(out + i * sizeof(S), &sample, sizeof(S));
    }
}

template <class S>
void decode_as(const unsigned char* in, std::size_t count, bool big_endian, float* out) {
    for (std::size_t i = 0; i < count; ++i) {
        unsigned char bytes[sizeof(S)];
        std::memcpy(bytes, in + i * sizeof(S), sizeof(S));
        if (big_endian) std::reverse(bytes, bytes + sizeof(S));
        S sample;
        std::memcpy(&sample, bytes, sizeof(S));
        out[i] = static_cast<float>(sample);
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

void encode_samples(std::span<const float> in, DType type, unsigned char* out) {
    dispatch(type, [&](auto tag) { encode_as<decltype(tag)>(in, out); });
}

void decode_samples(const unsigned char* in, std::size_t count, DType type, bool big_endian, float* out) {
    dispatch(type, [&](auto tag) { decode_as<decltype(tag)>(in, count, big_endian && sizeof(tag) > 1, out); });
}

VolumeSink::VolumeSink(VolumeInfo info, std::filesystem::path path) : info_(std::move(info)), path_(std::move(path)) {
    check_dims(info_.dims, info_.dtype, path_.string());
}

VolumeSink::~VolumeSink() {
    if (committed_) return;
    for (const auto& [temporary, target] : outputs_) {
        std::error_code ignored;
        std::filesystem::remove(temporary, ignored);
    }
}

void VolumeSink::add_output(std::filesystem::path temporary, std::filesystem::path target) {
    outputs_.emplace_back(std::move(temporary), std::move(target));
}

void VolumeSink::write_slab(std::size_t z0, std::size_t depth, std::span<const float> slab) {
    if (committed_) throw InvalidArgument(path_.string() + ": write after commit");
    if (z0 != written_)
        throw InvalidArgument(path_.string() + ": slab at z " + std::to_string(z0) + ", expected z " +
                              std::to_string(written_) + " (slabs must come in order)");
    if (z0 + depth > info_.dims[2])
        throw InvalidArgument(path_.string() + ": slab [" + std::to_string(z0) + ", " + std::to_string(z0 + depth) +
                              ") beyond the " + std::to_string(info_.dims[2]) + " slices");
    const std::size_t count = info_.slice_voxels() * depth;
    if (slab.size() < count)
        throw InvalidArgument(path_.string() + ": slab of " + std::to_string(slab.size()) + " floats, " +
                              std::to_string(count) + " needed");
    staging_.resize(count * dtype_size(info_.dtype));
    encode_samples(slab.first(count), info_.dtype, staging_.data());
    do_write_slab(z0, depth, staging_);
    written_ += depth;
}

void VolumeSink::commit() {
    if (committed_) return;
    if (written_ != info_.dims[2])
        throw InvalidArgument(path_.string() + ": " + std::to_string(written_) + " of " + std::to_string(info_.dims[2]) +
                              " slices written");
    do_finish();
    for (const auto& [temporary, target] : outputs_) {
        std::error_code ec;
        std::filesystem::rename(temporary, target, ec);
        if (ec) throw IoError("cannot rename " + temporary.string() + " to " + target.string() + ": " + ec.message());
    }
    committed_ = true;
}

}  // namespace tamr
