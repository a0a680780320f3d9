#include "tamr/eval/wavelet.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

namespace {

constexpr double kSqrt2 = 1.41421356237309504880;
constexpr double kHalfSqrt2 = 0.70710678118654752440;  // 1 / sqrt(2)
constexpr double kSqrt3 = 1.73205080756887729353;

// One line of m >= 2 samples, split into its ceil(m/2) even samples s (the low-pass part) and
// its floor(m/2) odd samples d (the detail part), both contiguous.
struct Line {
    double* s;
    double* d;
    std::size_t evens;
    std::size_t odds;
};

// Haar. An odd length's last sample x pairs with its mirror image: low (x + x)/sqrt2, detail 0
// (dropped), so a constant stays constant in the low band.
void haar_forward(const Line& line) {
    for (std::size_t n = 0; n < line.odds; ++n) {
        const double a = line.s[n], b = line.d[n];
        line.s[n] = (a + b) * kHalfSqrt2;
        line.d[n] = (a - b) * kHalfSqrt2;
    }
    if (line.evens > line.odds) line.s[line.odds] = (line.s[line.odds] + line.s[line.odds]) * kHalfSqrt2;
}

void haar_inverse(const Line& line) {
    for (std::size_t n = 0; n < line.odds; ++n) {
        const double low = line.s[n], high = line.d[n];
        line.s[n] = (low + high) * kHalfSqrt2;
        line.d[n] = (low - high) * kHalfSqrt2;
    }
    if (line.evens > line.odds) line.s[line.odds] *= kHalfSqrt2;
}

// Daubechies D4 by the lifting factorization of Daubechies & Sweldens 1998 (Sec. 7, "Daubechies
// 4-tap"), periodic over the floor(m/2) pairs: an orthonormal transform of the even prefix. An
// odd length's last sample is the tail haar_forward() handles.
constexpr double kD4Predict0 = kSqrt3 / 4;
constexpr double kD4Predict1 = (kSqrt3 - 2) / 4;
constexpr double kD4LowScale = (kSqrt3 - 1) / kSqrt2;   // its inverse is kD4HighScale:
constexpr double kD4HighScale = (kSqrt3 + 1) / kSqrt2;  // (sqrt3 - 1)(sqrt3 + 1) / 2 = 1

void d4_forward(const Line& line) {
    double* s = line.s;
    double* d = line.d;
    const std::size_t pairs = line.odds;
    for (std::size_t n = 0; n < pairs; ++n) s[n] += kSqrt3 * d[n];
    d[0] -= kD4Predict0 * s[0] + kD4Predict1 * s[pairs - 1];
    for (std::size_t n = 1; n < pairs; ++n) d[n] -= kD4Predict0 * s[n] + kD4Predict1 * s[n - 1];
    for (std::size_t n = 0; n + 1 < pairs; ++n) s[n] -= d[n + 1];
    s[pairs - 1] -= d[0];
    for (std::size_t n = 0; n < pairs; ++n) s[n] *= kD4LowScale, d[n] *= kD4HighScale;
    if (line.evens > pairs) s[pairs] = (s[pairs] + s[pairs]) * kHalfSqrt2;
}

void d4_inverse(const Line& line) {
    double* s = line.s;
    double* d = line.d;
    const std::size_t pairs = line.odds;
    for (std::size_t n = 0; n < pairs; ++n) s[n] *= kD4HighScale, d[n] *= kD4LowScale;
    for (std::size_t n = 0; n + 1 < pairs; ++n) s[n] += d[n + 1];
    s[pairs - 1] += d[0];
    d[0] += kD4Predict0 * s[0] + kD4Predict1 * s[pairs - 1];
    for (std::size_t n = 1; n < pairs; ++n) d[n] += kD4Predict0 * s[n] + kD4Predict1 * s[n - 1];
    for (std::size_t n = 0; n < pairs; ++n) s[n] -= kSqrt3 * d[n];
    if (line.evens > pairs) s[pairs] *= kHalfSqrt2;
}

// CDF 9/7 lifting (JPEG 2000 Part 1, Annex F.3.8.2 and F.4.8.2) with whole-sample symmetric
// extension, x[-1] = x[1] and x[m] = x[m-2]: on the split line, the missing neighbour of an end
// sample is its one existing neighbour. The symmetric filters keep every lifted channel
// symmetric, so the same rule holds at every step.
constexpr double kAlpha = -1.586134342059924;  // JPEG 2000 Part 1, Table F.4
constexpr double kBeta = -0.052980118572961;
constexpr double kGamma = 0.882911075530934;
constexpr double kDelta = 0.443506852043971;
// The lifting steps give the low band a DC gain of 1.230174104914001 (JPEG 2000's K, which
// scales it to 1). Low *= sqrt2 / that = 1.1496043988602418 and high /= it bring the DC gain to
// sqrt2 and the transform close to orthonormal.
constexpr double kCdfScale = kSqrt2 / 1.230174104914001;

// d[n] += c (s[n] + s[n + 1])
void lift_details(const Line& line, double c) {
    for (std::size_t n = 0; n + 1 < line.evens && n < line.odds; ++n) line.d[n] += c * (line.s[n] + line.s[n + 1]);
    if (line.odds == line.evens) line.d[line.odds - 1] += 2 * c * line.s[line.evens - 1];
}

// s[n] += c (d[n - 1] + d[n])
void lift_lows(const Line& line, double c) {
    line.s[0] += 2 * c * line.d[0];
    for (std::size_t n = 1; n < line.odds; ++n) line.s[n] += c * (line.d[n - 1] + line.d[n]);
    if (line.evens > line.odds) line.s[line.evens - 1] += 2 * c * line.d[line.odds - 1];
}

void cdf97_forward(const Line& line) {
    lift_details(line, kAlpha);
    lift_lows(line, kBeta);
    lift_details(line, kGamma);
    lift_lows(line, kDelta);
    for (std::size_t n = 0; n < line.evens; ++n) line.s[n] *= kCdfScale;
    for (std::size_t n = 0; n < line.odds; ++n) line.d[n] *= 1 / kCdfScale;
}

void cdf97_inverse(const Line& line) {
    for (std::size_t n = 0; n < line.evens; ++n) line.s[n] *= 1 / kCdfScale;
    for (std::size_t n = 0; n < line.odds; ++n) line.d[n] *= kCdfScale;
    lift_lows(line, -kDelta);
    lift_details(line, -kGamma);
    lift_lows(line, -kBeta);
    lift_details(line, -kAlpha);
}

using LineTransform = void (*)(const Line&);

LineTransform line_transform(Wavelet wavelet, bool forward) {
    switch (wavelet) {
    case Wavelet::haar: return forward ? haar_forward : haar_inverse;
    case Wavelet::d4: return forward ? d4_forward : d4_inverse;
    case Wavelet::cdf97: return forward ? cdf97_forward : cdf97_inverse;
    }
    throw InvalidArgument("wavelet: unknown wavelet " + std::to_string(int(wavelet)));
}

// Lines along one axis are gathered into a scratch buffer in panels of this many neighbours
// along x, so that the strided reads along y and z use whole cache lines.
constexpr std::size_t kPanel = 8;

// Transforms every line along `axis` of the box [0, box) of the volume (dims x fastest) one
// level. The forward transform gathers a line split into evens then odds and scatters it
// contiguously (low band first); the inverse reads contiguously and scatters interleaved.
void transform_axis(double* volume, const std::array<std::size_t, 3>& dims, const std::array<std::size_t, 3>& box,
                    std::size_t axis, LineTransform transform, bool forward) {
    const std::size_t m = box[axis];
    if (m < 2) return;
    const std::size_t evens = (m + 1) / 2, odds = m / 2;
    const std::array<std::size_t, 3> strides{1, dims[0], dims[0] * dims[1]};
    const std::size_t p = axis == 0 ? 1 : 0;  // the axis panels run along
    const std::size_t q = 3 - axis - p;
    const std::size_t width = axis == 0 ? 1 : kPanel;  // along x the lines are contiguous already
    const std::size_t panels = (box[p] + width - 1) / width;
    const std::size_t units = panels * box[q];
    if (units == 0) return;
    const std::size_t sa = strides[axis], sp = strides[p], sq = strides[q];

    ThreadPool& pool = default_thread_pool();
    const std::size_t tasks = std::min(units, 8 * pool.size());
    pool.parallel_for(tasks, [&](std::size_t task) {
        std::vector<double> scratch(width * m);
        for (std::size_t u = units * task / tasks; u < units * (task + 1) / tasks; ++u) {
            const std::size_t first = (u % panels) * width;
            const std::size_t lines = std::min(width, box[p] - first);
            double* base = volume + first * sp + (u / panels) * sq;
            for (std::size_t i = 0; i < m; ++i) {
                const double* from = base + i * sa;
                double* to = scratch.data() + (forward ? (i % 2 ? evens + i / 2 : i / 2) : i);
                for (std::size_t j = 0; j < lines; ++j) to[j * m] = from[j * sp];
            }
            for (std::size_t j = 0; j < lines; ++j) {
                double* line = scratch.data() + j * m;
                transform(Line{line, line + evens, evens, odds});
            }
            for (std::size_t i = 0; i < m; ++i) {
                double* to = base + i * sa;
                const double* from = scratch.data() + (forward ? i : (i % 2 ? evens + i / 2 : i / 2));
                for (std::size_t j = 0; j < lines; ++j) to[j * sp] = from[j * m];
            }
        }
    });
}

void check_levels(const char* function, const Tensor<double>& volume, std::size_t levels) {
    if (volume.order() != 3)
        throw InvalidArgument(std::string(function) + ": needs an order-3 volume, not order " +
                              std::to_string(volume.order()));
    const std::size_t most = max_dwt_levels(volume.shape());
    if (levels > most)
        throw InvalidArgument(std::string(function) + ": " + std::to_string(levels) + " levels exceed the " +
                              std::to_string(most) + " that dims " + volume.shape().to_string() + " take");
}

// The low-pass box that level `level` (0-based) transforms: ceil(n / 2^level) on every axis.
std::array<std::size_t, 3> level_box(const Shape& dims, std::size_t level) {
    std::array<std::size_t, 3> box{dims[0], dims[1], dims[2]};
    for (std::size_t l = 0; l < level; ++l)
        for (auto& b : box) b = (b + 1) / 2;
    return box;
}

}  // namespace

std::string wavelet_name(Wavelet wavelet) {
    switch (wavelet) {
    case Wavelet::haar: return "haar";
    case Wavelet::d4: return "d4";
    case Wavelet::cdf97: return "cdf97";
    }
    throw InvalidArgument("wavelet_name: unknown wavelet " + std::to_string(int(wavelet)));
}

Wavelet parse_wavelet(const std::string& name) {
    for (const Wavelet w : {Wavelet::haar, Wavelet::d4, Wavelet::cdf97})
        if (name == wavelet_name(w)) return w;
    throw InvalidArgument("unknown wavelet '" + name + "' (expected haar, d4 or cdf97)");
}

std::size_t max_dwt_levels(const Shape& dims) {
    std::size_t longest = 0;
    for (const std::size_t n : dims.dims()) longest = std::max(longest, n);
    std::size_t levels = 0;
    for (std::size_t box = longest; (box + 1) / 2 >= 2; box = (box + 1) / 2) ++levels;
    return levels;
}

void forward_dwt(Tensor<double>& volume, Wavelet wavelet, std::size_t levels) {
    check_levels("forward_dwt", volume, levels);
    const LineTransform transform = line_transform(wavelet, true);
    const std::array<std::size_t, 3> dims{volume.dim(0), volume.dim(1), volume.dim(2)};
    for (std::size_t level = 0; level < levels; ++level) {
        const auto box = level_box(volume.shape(), level);
        for (std::size_t axis = 0; axis < 3; ++axis) transform_axis(volume.data(), dims, box, axis, transform, true);
    }
}

void inverse_dwt(Tensor<double>& coefficients, Wavelet wavelet, std::size_t levels) {
    check_levels("inverse_dwt", coefficients, levels);
    const LineTransform transform = line_transform(wavelet, false);
    const std::array<std::size_t, 3> dims{coefficients.dim(0), coefficients.dim(1), coefficients.dim(2)};
    for (std::size_t level = levels; level-- > 0;) {
        const auto box = level_box(coefficients.shape(), level);
        for (std::size_t axis = 3; axis-- > 0;) transform_axis(coefficients.data(), dims, box, axis, transform, false);
    }
}

double keep_largest(Tensor<double>& coefficients, std::size_t nnc) {
    const std::size_t count = coefficients.numel();
    double* c = coefficients.data();
    std::vector<double> magnitudes(count);
    for (std::size_t i = 0; i < count; ++i) {
        if (!std::isfinite(c[i]))
            throw InvalidArgument("keep_largest: coefficient " + std::to_string(i) + " is " + std::to_string(c[i]));
        magnitudes[i] = std::abs(c[i]);
    }
    const std::size_t kept = std::min(nnc, count);
    if (kept == 0) {
        std::fill(c, c + count, 0.0);
        return std::numeric_limits<double>::infinity();
    }
    std::nth_element(magnitudes.begin(), magnitudes.begin() + std::ptrdiff_t(kept - 1), magnitudes.end(),
                     std::greater<>());
    const double threshold = magnitudes[kept - 1];
    // Keep everything above the threshold and, of the magnitudes equal to it, the first ones.
    std::size_t above = 0;
    for (std::size_t i = 0; i < count; ++i) above += std::abs(c[i]) > threshold;
    std::size_t ties = kept - above;
    for (std::size_t i = 0; i < count; ++i) {
        const double a = std::abs(c[i]);
        if (a > threshold) continue;
        if (a == threshold && ties > 0) {
            --ties;
            continue;
        }
        c[i] = 0;
    }
    return threshold;
}

}  // namespace tamr
