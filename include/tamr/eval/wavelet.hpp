#pragma once
// Separable 3D discrete wavelet transforms and coefficient thresholding: the wavelet baseline of
// the evaluation (a volume approximated by its nnc largest wavelet coefficients, compared with a
// tensor approximation of as many coefficients).
//
// The pyramid is the standard dyadic 3D one: level l (1-based) transforms the low-pass box
// [0, ceil(n_x / 2^(l-1))) x [0, ceil(n_y / 2^(l-1))) x [0, ceil(n_z / 2^(l-1))) along x, then y,
// then z; along each axis a line of m samples becomes ceil(m/2) low-pass coefficients followed by
// floor(m/2) detail coefficients, so the next level's box is [0, ceil(n / 2^l)) on every axis.
// Lines of fewer than 2 samples are left as they are.
//
// d4 and cdf97 are lifting schemes (Daubechies & Sweldens 1998), so each inverse undoes its
// forward to rounding whatever the length and the boundary rule. All three have the low-pass DC
// gain sqrt(2) per axis (a constant c becomes low-pass coefficients c sqrt(2) and zero details).
// - haar: orthonormal ((a+b)/sqrt2, (a-b)/sqrt2). The last sample of an odd length is paired
//   with its mirror image: it goes to the low-pass part as (x+x)/sqrt2 and its zero detail is
//   dropped.
// - d4: the 4-tap orthogonal Daubechies wavelet, periodic on even lengths, which keeps it
//   exactly orthonormal (mirror extension cannot: D4's filters are not symmetric). An odd length
//   transforms its even prefix and treats its last sample as haar does.
// - cdf97: the JPEG 2000 irreversible 9/7 wavelet (JPEG 2000 Part 1, Annex F) with whole-sample
//   symmetric extension, scaled low *= K, high /= K with K = 1.149604398 so that it is close to
//   orthonormal (JPEG 2000's own scaling gives DC gain 1 instead).
// Only haar and d4 on even lengths preserve the sum of squares exactly.

#include <cstddef>
#include <string>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

enum class Wavelet { haar, d4, cdf97 };

/// "haar", "d4" or "cdf97".
std::string wavelet_name(Wavelet wavelet);

/// The wavelet of a wavelet_name(). Throws InvalidArgument naming the accepted names.
Wavelet parse_wavelet(const std::string& name);

/// The most levels forward_dwt() takes for these dims: the largest L such that the final
/// low-pass box, ceil(n / 2^L), still holds at least 2 samples along the longest axis (0 when
/// that axis is shorter than 3). Shorter axes stop being transformed once their box reaches 1
/// sample; axes of length 1 never are. Dims of any order.
std::size_t max_dwt_levels(const Shape& dims);

/// Multilevel 3D DWT of an order-3 volume, in place (the pyramid described above; the volume's
/// coefficients replace its samples). levels = 0 leaves it as it is. Lines run in parallel on
/// the default thread pool. Throws InvalidArgument for another order or levels above
/// max_dwt_levels(volume.shape()).
void forward_dwt(Tensor<double>& volume, Wavelet wavelet, std::size_t levels);

/// Undoes forward_dwt() of the same wavelet and levels, in place. Throws as forward_dwt().
void inverse_dwt(Tensor<double>& coefficients, Wavelet wavelet, std::size_t levels);

/// Zeroes all but the nnc coefficients of largest magnitude, in place; exactly min(nnc, numel)
/// are kept, ties broken in favour of the lower linear index. Returns the smallest kept
/// magnitude (+infinity when none is kept). Throws InvalidArgument for a coefficient that is not
/// finite.
double keep_largest(Tensor<double>& coefficients, std::size_t nnc);

}  // namespace tamr
