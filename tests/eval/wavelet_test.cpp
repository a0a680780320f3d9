#include "tamr/eval/wavelet.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

constexpr Wavelet kWavelets[] = {Wavelet::haar, Wavelet::d4, Wavelet::cdf97};

Tensor<double> random_volume(const Shape& dims, unsigned seed) {
    Tensor<double> v(dims);
    std::mt19937_64 generator(seed);
    std::uniform_real_distribution<double> uniform(0.5, 1.5);
    for (double& x : v.values()) x = uniform(generator);
    return v;
}

double max_difference(const Tensor<double>& a, const Tensor<double>& b) {
    double worst = 0;
    for (std::size_t i = 0; i < a.numel(); ++i) worst = std::max(worst, std::abs(a.data()[i] - b.data()[i]));
    return worst;
}

double sum_of_squares(const Tensor<double>& v) {
    double sum = 0;
    for (const double x : v.values()) sum += x * x;
    return sum;
}

double rmse(const Tensor<double>& a, const Tensor<double>& b) {
    double sum = 0;
    for (std::size_t i = 0; i < a.numel(); ++i) sum += (a.data()[i] - b.data()[i]) * (a.data()[i] - b.data()[i]);
    return std::sqrt(sum / double(a.numel()));
}

TEST(Wavelet, NamesRoundTripAndUnknownNamesAreRejected) {
    for (const Wavelet w : kWavelets) EXPECT_EQ(parse_wavelet(wavelet_name(w)), w);
    EXPECT_EQ(wavelet_name(Wavelet::cdf97), "cdf97");
    EXPECT_THROW(parse_wavelet("db4"), InvalidArgument);
    EXPECT_THROW(parse_wavelet(""), InvalidArgument);
    try {
        parse_wavelet("Haar");
        ADD_FAILURE() << "no exception";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("haar, d4 or cdf97"), std::string::npos) << e.what();
    }
}

TEST(Wavelet, MaxLevelsKeepTwoLowPassSamplesAlongTheLongestAxis) {
    EXPECT_EQ(max_dwt_levels(Shape{64, 64, 64}), 5u);  // 64 -> 2 after 5 halvings
    EXPECT_EQ(max_dwt_levels(Shape{17, 12, 9}), 4u);   // 17 -> 9, 5, 3, 2
    EXPECT_EQ(max_dwt_levels(Shape{33, 1, 7}), 5u);    // 33 -> 17, 9, 5, 3, 2
    EXPECT_EQ(max_dwt_levels(Shape{1, 3, 1}), 1u);
    EXPECT_EQ(max_dwt_levels(Shape{2, 2, 2}), 0u);
    EXPECT_EQ(max_dwt_levels(Shape{1, 1, 1}), 0u);
}

TEST(Wavelet, BadOrderAndTooManyLevelsAreRejected) {
    Tensor<double> v = random_volume(Shape{17, 12, 9}, 1);
    EXPECT_THROW(forward_dwt(v, Wavelet::haar, 5), InvalidArgument);
    EXPECT_THROW(inverse_dwt(v, Wavelet::cdf97, 5), InvalidArgument);
    Tensor<double> matrix{8, 8};
    EXPECT_THROW(forward_dwt(matrix, Wavelet::d4, 1), InvalidArgument);
    const Tensor<double> before = v;
    forward_dwt(v, Wavelet::cdf97, 0);
    EXPECT_EQ(max_difference(v, before), 0.0);
}

TEST(Wavelet, HaarPutsLowPassFirstAndRecursesOnIt) {
    Tensor<double> v{8, 1, 1};
    const double x[] = {1, 2, 3, 5, 4, 4, 0, 8};
    for (int i = 0; i < 8; ++i) v.data()[i] = x[i];
    forward_dwt(v, Wavelet::haar, 2);
    const double r = 1 / std::sqrt(2.0);
    // Level 1: lows (3, 8, 8, 8) r, details (-1, -2, 0, -8) r; level 2 on the lows: (11, 16) / 2, (-5, 0) / 2.
    const double expected[] = {5.5, 8, -2.5, 0, -r, -2 * r, 0, -8 * r};
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(v.data()[i], expected[i], 1e-14) << i;
}

TEST(Wavelet, EveryWaveletInvertsOnOddDims) {
    for (const Shape& dims : {Shape{17, 12, 9}, Shape{33, 1, 7}, Shape{3, 2, 5}}) {
        for (const Wavelet w : kWavelets) {
            for (const std::size_t levels : {std::size_t(1), max_dwt_levels(dims)}) {
                const Tensor<double> original = random_volume(dims, 7);
                Tensor<double> v = original;
                forward_dwt(v, w, levels);
                EXPECT_GT(max_difference(v, original), 0.1) << "the transform changed nothing";
                inverse_dwt(v, w, levels);
                EXPECT_LT(max_difference(v, original), 1e-10)
                    << wavelet_name(w) << " " << dims.to_string() << " at " << levels << " levels";
            }
        }
    }
}

TEST(Wavelet, HaarAndD4PreserveTheEnergyOnEvenDims) {
    for (const Shape& dims : {Shape{32, 16, 8}, Shape{12, 10, 6}, Shape{2, 4, 16}}) {
        for (const Wavelet w : {Wavelet::haar, Wavelet::d4}) {
            // 12x10x6 halves to odd lengths after one level, so it is checked at one level only.
            const std::size_t most = dims[0] == 12 ? 1 : max_dwt_levels(dims);
            for (std::size_t levels = 1; levels <= most; ++levels) {
                Tensor<double> v = random_volume(dims, 3);
                const double energy = sum_of_squares(v);
                forward_dwt(v, w, levels);
                EXPECT_NEAR(sum_of_squares(v) / energy, 1.0, 1e-9)
                    << wavelet_name(w) << " " << dims.to_string() << " at " << levels << " levels";
            }
        }
    }
}

// Every wavelet has DC gain sqrt2 and zero detail on a constant: each level multiplies the
// low-pass box by sqrt2 per axis it transforms and leaves nothing outside it.
TEST(Wavelet, ConstantGoesToItsLowPassBoxOnly) {
    for (const Shape& dims : {Shape{17, 12, 9}, Shape{16, 16, 16}}) {
        for (const Wavelet w : kWavelets) {
            Tensor<double> v(dims);
            v.fill(0.75);
            const std::size_t levels = max_dwt_levels(dims);
            forward_dwt(v, w, levels);
            std::array<std::size_t, 3> box{dims[0], dims[1], dims[2]};
            double low = 0.75;
            for (std::size_t l = 0; l < levels; ++l)
                for (auto& b : box) {
                    if (b >= 2) low *= std::sqrt(2.0);
                    b = (b + 1) / 2;
                }
            for (std::size_t z = 0; z < dims[2]; ++z)
                for (std::size_t y = 0; y < dims[1]; ++y)
                    for (std::size_t x = 0; x < dims[0]; ++x) {
                        if (x < box[0] && y < box[1] && z < box[2])
                            EXPECT_NEAR(v(x, y, z), low, 1e-12 * low) << wavelet_name(w) << " " << x << " " << y << " " << z;
                        else
                            EXPECT_LT(std::abs(v(x, y, z)), 1e-12) << wavelet_name(w) << " " << x << " " << y << " " << z;
                    }
        }
    }
}

// d4 has 2 vanishing moments and cdf97 has 4: on a linear ramp a detail coefficient vanishes
// unless its filter reaches past an end. Detail k sits at position 2k + 1; the cdf97 high-pass
// spans 2k - 2 .. 2k + 4, the d4 one 2k - 2 .. 2k + 1 and wraps round for k = 0.
TEST(Wavelet, RampHasNoDetailAwayFromTheBoundary) {
    const Shape dims{20, 19, 16};
    for (const Wavelet w : {Wavelet::d4, Wavelet::cdf97}) {
        Tensor<double> v(dims);
        for (std::size_t z = 0; z < dims[2]; ++z)
            for (std::size_t y = 0; y < dims[1]; ++y)
                for (std::size_t x = 0; x < dims[0]; ++x) v(x, y, z) = 1 + 0.5 * double(x) + 0.25 * double(y) - 0.3 * double(z);
        forward_dwt(v, w, 1);
        const auto interior_detail = [&](std::size_t axis, std::size_t i) {
            const std::size_t evens = (dims[axis] + 1) / 2;
            if (i < evens) return false;
            const std::size_t k = i - evens;
            return w == Wavelet::d4 ? k >= 1 : k >= 1 && 2 * k + 5 <= dims[axis];
        };
        std::size_t checked = 0;
        double largest_boundary_detail = 0;
        for (std::size_t z = 0; z < dims[2]; ++z)
            for (std::size_t y = 0; y < dims[1]; ++y)
                for (std::size_t x = 0; x < dims[0]; ++x) {
                    if (interior_detail(0, x) || interior_detail(1, y) || interior_detail(2, z)) {
                        EXPECT_LT(std::abs(v(x, y, z)), 1e-12) << wavelet_name(w) << " " << x << " " << y << " " << z;
                        ++checked;
                    } else if (x >= 10) {
                        largest_boundary_detail = std::max(largest_boundary_detail, std::abs(v(x, y, z)));
                    }
                }
        EXPECT_GT(checked, dims.numel() / 2);
        EXPECT_GT(largest_boundary_detail, 1e-3) << "the boundary is expected to cost detail";
    }
}

TEST(Wavelet, KeepLargestKeepsExactlyNncAndBreaksTiesByIndex) {
    Tensor<double> v{4, 3, 1};
    const double x[] = {0.5, -3, 2, -2, 1, 2, -0.25, 4, 2, 0.125, -1, 0.75};
    for (int i = 0; i < 12; ++i) v.data()[i] = x[i];
    Tensor<double> kept = v;
    // Magnitudes 4, 3 then four 2s at indices 2, 3, 5, 8: nnc = 4 keeps indices 2 and 3.
    EXPECT_EQ(keep_largest(kept, 4), 2.0);
    std::vector<std::size_t> nonzero;
    for (std::size_t i = 0; i < 12; ++i)
        if (kept.data()[i] != 0) {
            nonzero.push_back(i);
            EXPECT_EQ(kept.data()[i], x[i]);
        }
    EXPECT_EQ(nonzero, (std::vector<std::size_t>{1, 2, 3, 7}));

    for (std::size_t nnc = 0; nnc <= 14; ++nnc) {
        Tensor<double> t = v;
        const double threshold = keep_largest(t, nnc);
        std::size_t count = 0;
        double smallest = INFINITY;
        for (const double c : t.values())
            if (c != 0) ++count, smallest = std::min(smallest, std::abs(c));
        EXPECT_EQ(count, std::min<std::size_t>(nnc, 12)) << nnc;
        EXPECT_EQ(threshold, smallest) << nnc;
    }

    Tensor<double> bad = v;
    bad.data()[5] = NAN;
    EXPECT_THROW(keep_largest(bad, 3), InvalidArgument);
}

// The approximation error of the nnc = 2% largest coefficients at full levels, per wavelet.
std::array<double, 3> approximation_errors(const Tensor<double>& original) {
    std::array<double, 3> error{};
    for (const Wavelet w : kWavelets) {
        Tensor<double> v = original;
        const std::size_t levels = max_dwt_levels(v.shape());
        forward_dwt(v, w, levels);
        keep_largest(v, original.numel() / 50);
        inverse_dwt(v, w, levels);
        error[std::size_t(w)] = rmse(v, original);
    }
    return error;
}

TEST(Wavelet, Cdf97ApproximatesSmoothVolumesBetterThanHaar) {
    // Marschner-Lobb: RMSE 0.055 (haar), 0.051 (d4), 0.044 (cdf97).
    const auto ml = approximation_errors(Tensor<double>::from(marschner_lobb(Shape{64, 64, 64}).view()));
    EXPECT_LT(ml[std::size_t(Wavelet::cdf97)], ml[std::size_t(Wavelet::haar)]);
    // Smooth sines: RMSE 0.054 (haar), 0.017 (d4), 0.0023 (cdf97).
    Tensor<double> sines{64, 64, 64};
    for (std::size_t z = 0; z < 64; ++z)
        for (std::size_t y = 0; y < 64; ++y)
            for (std::size_t x = 0; x < 64; ++x)
                sines(x, y, z) = std::sin(0.11 * double(x) + 0.3) * std::cos(0.07 * double(y)) +
                                 0.5 * std::sin(0.05 * double(z) + 0.13 * double(x));
    const auto smooth = approximation_errors(sines);
    EXPECT_LT(smooth[std::size_t(Wavelet::cdf97)], 0.2 * smooth[std::size_t(Wavelet::haar)]);
    EXPECT_LT(smooth[std::size_t(Wavelet::d4)], smooth[std::size_t(Wavelet::haar)]);
}

}  // namespace
}  // namespace tamr
