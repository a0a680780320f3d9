#pragma once
// ZFP (Lindstrom 2014; Debian's libzfp 1.0), the standard random-access compressor of floating
// point arrays, as a baseline for the evaluation and the decode benchmark. The volume is cut
// into z-slabs compressed as separate streams, so decompression runs on every pool thread (zfp
// itself decompresses serially); a slab of 64 slices costs nothing in rate (4^3 blocks).
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// Whether this build has ZFP (CMake option TAMR_WITH_ZFP); without it the functions below
/// throw Unsupported.
bool zfp_supported();

struct ZfpSettings {
    enum class Mode { rate, accuracy, reversible };
    Mode mode = Mode::rate;
    double value = 8;  ///< bits per value (rate) or the absolute error tolerance (accuracy); unused by reversible (lossless)
};

struct ZfpVolume {
    std::array<std::size_t, 3> dims{0, 0, 0};
    std::size_t slab = 64;
    ZfpSettings settings;
    std::vector<std::vector<unsigned char>> chunks;  ///< one zfp stream per slab
    std::size_t bytes() const;
    double bits_per_voxel() const;
};

/// Compresses an order-3 float volume. Throws InvalidArgument for a bad setting, Error when
/// zfp fails.
ZfpVolume zfp_compress(TensorView<const float> volume, const ZfpSettings& settings, std::size_t slab = 64);
/// Decompresses all of it into `out` (dims[0] * dims[1] * dims[2] floats, x fastest), slabs in
/// parallel on the thread pool.
void zfp_decompress(const ZfpVolume& volume, float* out);

/// ZFP in its error-bounded (fixed-accuracy) mode at the coarsest tolerance whose PSNR (over
/// the volume's range) is at least `psnr`: a bisection on the tolerance in log scale, about 20
/// compressions; an infinite `psnr` (a lossless tamr file) gets ZFP's reversible (lossless)
/// mode (for any volume). Throws InvalidArgument for a constant volume at a finite PSNR, or a
/// PSNR that is NaN or -inf.
ZfpVolume zfp_at_psnr(TensorView<const float> volume, double psnr);

}  // namespace tamr
