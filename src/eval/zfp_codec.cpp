#include "tamr/eval/zfp_codec.hpp"

#include "tamr/config.hpp"
#include "tamr/eval/metrics.hpp"

#if TAMR_WITH_ZFP
#include <zfp.h>
#endif

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

bool zfp_supported() { return TAMR_WITH_ZFP; }

std::size_t ZfpVolume::bytes() const {
    std::size_t total = 0;
    for (const auto& c : chunks) total += c.size();
    return total;
}

double ZfpVolume::bits_per_voxel() const {
    return 8.0 * double(bytes()) / double(dims[0] * dims[1] * dims[2]);
}

#if TAMR_WITH_ZFP

namespace {

struct StreamDeleter {
    void operator()(zfp_stream* s) const { zfp_stream_close(s); }
};
struct FieldDeleter {
    void operator()(zfp_field* f) const { zfp_field_free(f); }
};
struct BitstreamDeleter {
    void operator()(bitstream* b) const { stream_close(b); }
};

std::unique_ptr<zfp_stream, StreamDeleter> make_stream(const ZfpSettings& s) {
    std::unique_ptr<zfp_stream, StreamDeleter> stream(zfp_stream_open(nullptr));
    if (s.mode == ZfpSettings::Mode::rate) zfp_stream_set_rate(stream.get(), s.value, zfp_type_float, 3, zfp_false);
    else if (s.mode == ZfpSettings::Mode::reversible) zfp_stream_set_reversible(stream.get());
    else zfp_stream_set_accuracy(stream.get(), s.value);
    return stream;
}

}  // namespace

ZfpVolume zfp_compress(TensorView<const float> volume, const ZfpSettings& settings, std::size_t slab) {
    if (volume.order() != 3 || !volume.is_contiguous()) throw InvalidArgument("zfp: needs a contiguous order-3 volume");
    if (settings.mode != ZfpSettings::Mode::reversible && (!(settings.value > 0) || !std::isfinite(settings.value)))
        throw InvalidArgument("zfp: the rate or tolerance must be positive, not " + std::to_string(settings.value));
    if (slab < 4) throw InvalidArgument("zfp: slabs of at least 4 slices");
    ZfpVolume out;
    out.dims = {volume.dim(0), volume.dim(1), volume.dim(2)};
    out.slab = slab;
    out.settings = settings;
    const std::size_t slice = out.dims[0] * out.dims[1];
    const std::size_t count = (out.dims[2] + slab - 1) / slab;
    out.chunks.resize(count);
    default_thread_pool().parallel_for(count, [&](std::size_t c) {
        const std::size_t z = c * slab, depth = std::min(slab, out.dims[2] - z);
        std::unique_ptr<zfp_field, FieldDeleter> field(zfp_field_3d(const_cast<float*>(volume.data() + z * slice), zfp_type_float,
                                                                    out.dims[0], out.dims[1], depth));
        auto stream = make_stream(settings);
        std::vector<unsigned char> buffer(zfp_stream_maximum_size(stream.get(), field.get()));
        std::unique_ptr<bitstream, BitstreamDeleter> bits(stream_open(buffer.data(), buffer.size()));
        zfp_stream_set_bit_stream(stream.get(), bits.get());
        zfp_stream_rewind(stream.get());
        const std::size_t size = zfp_compress(stream.get(), field.get());
        if (size == 0) throw Error("zfp: compression failed");
        buffer.resize(size);
        out.chunks[c] = std::move(buffer);
    });
    return out;
}

void zfp_decompress(const ZfpVolume& volume, float* out) {
    const std::size_t slice = volume.dims[0] * volume.dims[1];
    default_thread_pool().parallel_for(volume.chunks.size(), [&](std::size_t c) {
        const std::size_t z = c * volume.slab, depth = std::min(volume.slab, volume.dims[2] - z);
        std::unique_ptr<zfp_field, FieldDeleter> field(
            zfp_field_3d(out + z * slice, zfp_type_float, volume.dims[0], volume.dims[1], depth));
        auto stream = make_stream(volume.settings);
        auto& chunk = const_cast<std::vector<unsigned char>&>(volume.chunks[c]);
        std::unique_ptr<bitstream, BitstreamDeleter> bits(stream_open(chunk.data(), chunk.size()));
        zfp_stream_set_bit_stream(stream.get(), bits.get());
        zfp_stream_rewind(stream.get());
        if (!zfp_decompress(stream.get(), field.get())) throw Error("zfp: decompression failed");
    });
}

ZfpVolume zfp_at_psnr(TensorView<const float> volume, double psnr) {
    if (std::isnan(psnr) || psnr == -INFINITY) throw InvalidArgument("zfp_at_psnr: the PSNR is NaN or -inf");
    if (psnr == INFINITY) return zfp_compress(volume, {ZfpSettings::Mode::reversible, 0});
    float lo = volume.data()[0], hi = lo;
    const std::size_t count = volume.dim(0) * volume.dim(1) * volume.dim(2);
    for (std::size_t i = 0; i < count; ++i) lo = std::min(lo, volume.data()[i]), hi = std::max(hi, volume.data()[i]);
    if (!(hi > lo)) throw InvalidArgument("zfp_at_psnr: a constant volume");
    const auto psnr_of = [&](const ZfpVolume& z) {
        Tensor<float> back(volume.shape(), uninitialized);
        zfp_decompress(z, back.data());
        return compare(volume, back.view()).psnr_db();
    };
    // Tolerances from range·1e-7 (beyond any float PSNR asked for) to the range itself.
    double fine = std::log(double(hi - lo) * 1e-7), coarse = std::log(double(hi - lo));
    ZfpVolume best = zfp_compress(volume, {ZfpSettings::Mode::accuracy, std::exp(fine)});
    for (int i = 0; i < 20; ++i) {
        const double middle = 0.5 * (fine + coarse);
        ZfpVolume z = zfp_compress(volume, {ZfpSettings::Mode::accuracy, std::exp(middle)});
        if (psnr_of(z) >= psnr) {
            best = std::move(z);
            fine = middle;
        } else {
            coarse = middle;
        }
    }
    return best;
}

#else

namespace {
[[noreturn]] void unsupported() { throw Unsupported("the ZFP baseline needs a tamr built with -DTAMR_WITH_ZFP=ON"); }
}  // namespace

ZfpVolume zfp_compress(TensorView<const float>, const ZfpSettings&, std::size_t) { unsupported(); }
void zfp_decompress(const ZfpVolume&, float*) { unsupported(); }
ZfpVolume zfp_at_psnr(TensorView<const float>, double) { unsupported(); }

#endif

}  // namespace tamr
