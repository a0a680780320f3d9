#include "tamr/codec/step_quantizer.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

// A smooth, random-ish 16^3 brick in [0, ~100]: a few seeded plane waves and Gaussians plus a
// little noise, so the core has a decaying spectrum and a long tail of small values.
Tensor<float> smooth_brick(std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    std::uniform_real_distribution<double> u(0, 1);
    struct Wave { double kx, ky, kz, phase, amplitude; };
    std::vector<Wave> waves;
    for (int i = 0; i < 6; ++i) waves.push_back({u(engine) * 0.5, u(engine) * 0.5, u(engine) * 0.5, 6.283 * u(engine), 10 * u(engine)});
    const double cx = 16 * u(engine), cy = 16 * u(engine), cz = 16 * u(engine);
    std::normal_distribution<double> noise(0, 0.05);
    Tensor<float> t(Shape{16, 16, 16});
    for (std::size_t z = 0; z < 16; ++z)
        for (std::size_t y = 0; y < 16; ++y)
            for (std::size_t x = 0; x < 16; ++x) {
                double v = 40 + 50 * std::exp(-((x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz)) / 30);
                for (const Wave& w : waves) v += w.amplitude * std::sin(w.kx * x + w.ky * y + w.kz * z + w.phase);
                t(x, y, z) = static_cast<float>(v + noise(engine));
            }
    return t;
}

TuckerModel<float> full_rank_hosvd(const Tensor<float>& brick) {
    const std::vector<std::size_t> full{brick.dim(0), brick.dim(1), brick.dim(2)};
    return hosvd<float>(brick.view(), full, ModeSolver::eig);
}

double rmse(const Tensor<float>& a, const Tensor<float>& b) {
    double sum = 0;
    for (std::size_t i = 0; i < a.numel(); ++i) {
        const double e = double(a.data()[i]) - double(b.data()[i]);
        sum += e * e;
    }
    return std::sqrt(sum / double(a.numel()));
}

double largest_core_magnitude(const TuckerModel<float>& m) {
    double worst = 0;
    for (float v : m.core.values()) worst = std::max(worst, double(std::fabs(v)));
    return worst;
}

const double kSteps[] = {0.002, 0.005, 0.01, 0.03, 0.1, 0.3, 1, 3, 10};

// Every exponent a payload may hold (0..96, and the rest of the byte): 2^(-e/4) correctly rounded
// (from long double), and the very floats glibc's exp2f gave before the table, so files written
// then decode to the same factors.
TEST(StepQuantizer, FactorStepsAreTheCorrectlyRoundedPowers) {
    for (unsigned e = 0; e < 256; ++e) {
        const float expected = static_cast<float>(std::exp2(-static_cast<long double>(e) / 4));
        EXPECT_EQ(factor_step(static_cast<std::uint8_t>(e)), expected) << e;
        if (e <= 96) EXPECT_EQ(factor_step(static_cast<std::uint8_t>(e)), std::exp2(-float(e) / 4.f)) << e;
    }
}

TEST(StepQuantizer, ReconstructionErrorIsAboutTheUniformQuantizationErrorAndFallsWithTheStep) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
        const Tensor<float> brick = smooth_brick(seed);
        const TuckerModel<float> model = full_rank_hosvd(brick);
        double previous = INFINITY;
        for (auto it = std::rbegin(kSteps); it != std::rend(kSteps); ++it) {
            const double step = *it;
            const QuantizedTucker q = quantize_with_step(model, {step});
            ASSERT_GT(q.ranks[0], 0u) << "step " << step;
            const double e = rmse(reconstruct(dequantize(q, float(step))), brick);
            EXPECT_LT(e, step / std::sqrt(12.0) * 1.5) << "seed " << seed << ", step " << step;
            EXPECT_LT(e, previous) << "seed " << seed << ", step " << step;
            previous = e;
        }
    }
}

TEST(StepQuantizer, RanksStayWithinTheDimsAndShrinkAsTheStepGrows) {
    for (std::uint64_t seed : {1u, 4u}) {
        const TuckerModel<float> model = full_rank_hosvd(smooth_brick(seed));
        std::array<std::uint32_t, 3> previous{16, 16, 16};
        bool shrank = false;
        for (double step : kSteps) {
            const QuantizedTucker q = quantize_with_step(model, {step});
            for (std::size_t n = 0; n < 3; ++n) {
                EXPECT_LE(q.ranks[n], 16u);
                EXPECT_LE(q.ranks[n], previous[n]) << "seed " << seed << ", step " << step << ", mode " << n;
                shrank |= q.ranks[n] < previous[n];
            }
            previous = q.ranks;
            // The vectors fit the ranks, and the model is exactly codes x step.
            ASSERT_EQ(q.dims, (std::array<std::uint32_t, 3>{16, 16, 16}));
            ASSERT_EQ(q.core.size(), q.core_size());
            const TuckerModel<float> d = dequantize(q, float(step));
            ASSERT_EQ(d.core.shape(), (Shape{q.ranks[0], q.ranks[1], q.ranks[2]}));
            for (std::size_t i = 0; i < q.core.size(); ++i) ASSERT_EQ(d.core.data()[i], float(q.core[i]) * float(step));
            for (std::size_t n = 0; n < 3; ++n) {
                ASSERT_EQ(d.factors[n].shape(), (Shape{16, q.ranks[n]}));
                ASSERT_EQ(q.factor_exponents[n].size(), q.ranks[n]);
            }
        }
        EXPECT_TRUE(shrank) << "ranks never fell over steps 0.002 to 10";
    }
}

TEST(StepQuantizer, CoreCodesAreTheRoundedCoefficientsAndEachModeEndsAtANonZeroSlice) {
    // Ranks are prefixes: inside them every code is the rounded coefficient; a mode never keeps
    // a trailing slice without a non-zero code (slices whose codes cost more bits than the error
    // they remove may go too, so ranks are at most the box of the non-zero codes).
    for (double step : {0.02, 0.2, 2.0}) {
        const TuckerModel<float> model = full_rank_hosvd(smooth_brick(6));
        const QuantizedTucker q = quantize_with_step(model, {step});
        const auto& r = q.ranks;
        std::array<bool, 3> last_slice_used{false, false, false};
        std::array<std::uint32_t, 3> box{0, 0, 0};
        for (std::size_t k = 0; k < 16; ++k)
            for (std::size_t j = 0; j < 16; ++j)
                for (std::size_t i = 0; i < 16; ++i) {
                    const double x = model.core(i, j, k);
                    const double want = std::copysign(std::floor(std::fabs(x) / step + 0.5), x);
                    if (want != 0) {
                        box[0] = std::max(box[0], std::uint32_t(i + 1));
                        box[1] = std::max(box[1], std::uint32_t(j + 1));
                        box[2] = std::max(box[2], std::uint32_t(k + 1));
                    }
                    if (i < r[0] && j < r[1] && k < r[2]) {
                        const std::int32_t c = q.core[i + r[0] * (j + std::size_t(r[1]) * k)];
                        ASSERT_EQ(double(c), want) << "step " << step << ", " << i << "," << j << "," << k;
                        if (c != 0) {
                            last_slice_used[0] |= i + 1 == r[0];
                            last_slice_used[1] |= j + 1 == r[1];
                            last_slice_used[2] |= k + 1 == r[2];
                        }
                    }
                }
        EXPECT_EQ(last_slice_used, (std::array<bool, 3>{true, true, true})) << "step " << step;
        for (std::size_t n = 0; n < 3; ++n) EXPECT_LE(r[n], box[n]) << "step " << step << ", mode " << n;
    }
}

TEST(StepQuantizer, FactorColumnsCarryTheStepOfTheirCoreSlice) {
    // Column c of U_n: step factor_scale * step / ||core slice c|| as 2^(-e/4), so within a
    // factor 2^(1/8) of it; its codes are the column at that step.
    const TuckerModel<float> model = full_rank_hosvd(smooth_brick(8));
    const double step = 0.05;
    for (double scale : {0.5, 1.0, 2.0}) {
        StepQuantization s;
        s.step = step;
        s.factor_scale = scale;
        const QuantizedTucker q = quantize_with_step(model, s);
        const auto& r = q.ranks;
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t c = 0; c < r[n]; ++c) {
                // The slice of the full-rank codes (before any trailing slice is dropped).
                double energy = 0;
                for (std::size_t k = 0; k < 16; ++k)
                    for (std::size_t j = 0; j < 16; ++j)
                        for (std::size_t i = 0; i < 16; ++i) {
                            const std::size_t index[3] = {i, j, k};
                            if (index[n] != c) continue;
                            const double v = std::floor(std::fabs(double(model.core(i, j, k))) / step + 0.5) * step;
                            energy += v * v;
                        }
                const double fs = factor_step(q.factor_exponents[n][c]);
                if (energy == 0) continue;
                const double want = std::min(1.0, scale * step / std::sqrt(energy));
                if (q.factor_exponents[n][c] > 0 && q.factor_exponents[n][c] < 255) {
                    EXPECT_LE(fs, want * std::exp2(1.0 / 8) * (1 + 1e-6)) << "mode " << n << " column " << c;
                    EXPECT_GE(fs, want * std::exp2(-1.0 / 8) * (1 - 1e-6)) << "mode " << n << " column " << c;
                }
                for (std::size_t row = 0; row < 16; ++row)
                    ASSERT_LE(std::fabs(double(q.factors[n][row + 16 * c]) * fs - model.factors[n](row, c)), fs / 2 * (1 + 1e-5));
            }
    }
}

TEST(StepQuantizer, AStepAboveTwiceEveryCoreValueGivesRanksZero) {
    const TuckerModel<float> model = full_rank_hosvd(smooth_brick(2));
    const double largest = largest_core_magnitude(model);
    const QuantizedTucker none = quantize_with_step(model, {2.01 * largest});
    EXPECT_EQ(none.ranks, (std::array<std::uint32_t, 3>{0, 0, 0}));
    EXPECT_TRUE(none.core.empty());
    EXPECT_FALSE(none.has_factors());
    // Codes round to nearest: a step between the largest value and twice it keeps that one.
    const QuantizedTucker one = quantize_with_step(model, {1.5 * largest});
    EXPECT_EQ(one.ranks, (std::array<std::uint32_t, 3>{1, 1, 1}));
    ASSERT_EQ(one.core.size(), 1u);
    EXPECT_EQ(std::abs(one.core[0]), 1);
    // A deadzone drops it.
    EXPECT_EQ(quantize_with_step(model, {1.5 * largest, 1, 0.4}).ranks, (std::array<std::uint32_t, 3>{0, 0, 0}));
}

TEST(StepQuantizer, ACoreOnlyModelQuantizesWithoutFactors) {
    TuckerModel<float> core_only;
    core_only.core = full_rank_hosvd(smooth_brick(3)).core;
    const QuantizedTucker q = quantize_with_step(core_only, {0.1});
    EXPECT_FALSE(q.has_factors());
    EXPECT_EQ(q.dims, (std::array<std::uint32_t, 3>{0, 0, 0}));
    ASSERT_GT(q.ranks[0], 0u);
    const TuckerModel<float> d = dequantize(q, 0.1f);
    EXPECT_TRUE(d.factors.empty());
    double worst = 0;
    for (std::size_t k = 0; k < q.ranks[2]; ++k)
        for (std::size_t j = 0; j < q.ranks[1]; ++j)
            for (std::size_t i = 0; i < q.ranks[0]; ++i) worst = std::max(worst, std::fabs(double(d.core(i, j, k)) - core_only.core(i, j, k)));
    EXPECT_LE(worst, 0.05 * (1 + 1e-5));
}

TEST(StepQuantizer, StepsThatAreNotFiniteAndPositiveOrTooFineAreRejected) {
    const TuckerModel<float> model = full_rank_hosvd(smooth_brick(1));
    for (double step : {0.0, -1.0, -0.0, std::nan(""), std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()})
        EXPECT_THROW(quantize_with_step(model, {step}), InvalidArgument) << step;
    // A code above 2^30 cannot be coded.
    EXPECT_THROW(quantize_with_step(model, {largest_core_magnitude(model) / 2e9}), InvalidArgument);
    EXPECT_THROW(quantize_with_step(model, {0.1, 0.0, 0}), InvalidArgument);
    EXPECT_THROW(quantize_with_step(model, {0.1, 1, 0.5}), InvalidArgument);
    EXPECT_THROW(quantize_with_step(model, {0.1, 1, -0.1}), InvalidArgument);
    EXPECT_THROW(quantize_with_step(model, {0.1, 1, 0, -1}), InvalidArgument);
    EXPECT_THROW(quantize_with_step(model, {0.1, 1, 0, std::nan("")}), InvalidArgument);
}

TEST(StepQuantizer, OptimizedCodesMoveTowardZeroSpendFewerBitsAndTheirTrailingSlicesGo) {
    // With rdo, a code inside the ranks is the rounded one, one step nearer zero, or zero; each
    // mode still ends at a non-zero slice (an all-zero trailing slice goes); and the stream is
    // smaller for a larger error, the trade optimize_core_codes makes.
    for (double step : {0.05, 0.5, 2.0}) {
        const TuckerModel<float> model = full_rank_hosvd(smooth_brick(8));
        const QuantizedTucker rounded = quantize_with_step(model, {step, 1, 0});
        const QuantizedTucker optimized = quantize_with_step(model, {step, 1, 0, 1});
        const auto& r = optimized.ranks;
        std::array<bool, 3> last_slice_used{false, false, false};
        std::size_t moved = 0;
        for (std::size_t k = 0; k < r[2]; ++k)
            for (std::size_t j = 0; j < r[1]; ++j)
                for (std::size_t i = 0; i < r[0]; ++i) {
                    const double x = model.core(i, j, k);
                    const double want = std::copysign(std::floor(std::fabs(x) / step + 0.5), x);
                    const std::int32_t c = optimized.core[i + r[0] * (j + std::size_t(r[1]) * k)];
                    ASSERT_TRUE(c == want || c == 0 || double(c) == want - std::copysign(1.0, want))
                        << "step " << step << ", " << i << "," << j << "," << k << ": " << c << " for " << want;
                    moved += double(c) != want;
                    if (c != 0) {
                        last_slice_used[0] |= i + 1 == r[0];
                        last_slice_used[1] |= j + 1 == r[1];
                        last_slice_used[2] |= k + 1 == r[2];
                    }
                }
        EXPECT_GT(moved, 0u) << "step " << step;
        EXPECT_EQ(last_slice_used, (std::array<bool, 3>{true, true, true})) << "step " << step;
        for (std::size_t n = 0; n < 3; ++n) EXPECT_LE(r[n], rounded.ranks[n]) << "step " << step << ", mode " << n;
        EXPECT_LT(encode_coefficients(optimized).size(), encode_coefficients(rounded).size()) << "step " << step;
        // The core's error (the brick's, but for the factors' own rounding) grows.
        const auto core_error = [&](const QuantizedTucker& q) {
            double sum = 0;
            for (std::size_t k = 0; k < 16; ++k)
                for (std::size_t j = 0; j < 16; ++j)
                    for (std::size_t i = 0; i < 16; ++i) {
                        const bool kept = i < q.ranks[0] && j < q.ranks[1] && k < q.ranks[2];
                        const double c = kept ? q.core[i + q.ranks[0] * (j + std::size_t(q.ranks[1]) * k)] * step : 0.0;
                        sum += (c - model.core(i, j, k)) * (c - model.core(i, j, k));
                    }
            return sum;
        };
        EXPECT_GT(core_error(optimized), core_error(rounded)) << "step " << step;
    }
}

TEST(StepQuantizer, IntegerSamplesBelowOneUnitOfStepAreOnlyRounded) {
    const StepQuantization s{0.5, 1, 0.1, 1};
    EXPECT_EQ(for_samples(s, DType::u8).rdo, 0);
    EXPECT_EQ(for_samples(s, DType::i16).rdo, 0);
    EXPECT_EQ(for_samples(s, DType::f32).rdo, 1);
    EXPECT_EQ(for_samples({2.0, 1, 0.1, 1}, DType::u16).rdo, 1);
    EXPECT_EQ(for_samples(s, DType::u8).step, 0.5);
}

// Level steps: step · growth^level; with a coarse cap (the error-bounded mode) levels 1 and
// coarser at most cap · growth, the same at every coarser level.
TEST(StepQuantizer, CoarseLevelStepsGrowByLevelUpToTheCapTimesOneGrowth) {
    for (std::size_t level = 0; level < 5; ++level)
        EXPECT_DOUBLE_EQ(coded_level_step(3, 0, 2, level), 3 * std::pow(2.0, double(level))) << level;
    EXPECT_DOUBLE_EQ(coded_level_step(4096, 16, 2, 0), 4096);  // level 0 keeps its own step
    for (std::size_t level = 1; level < 5; ++level) EXPECT_DOUBLE_EQ(coded_level_step(4096, 16, 2, level), 32) << level;
    // A level-0 step below the cap grows until it meets cap · growth.
    EXPECT_DOUBLE_EQ(coded_level_step(5, 16, 2, 1), 10);
    EXPECT_DOUBLE_EQ(coded_level_step(5, 16, 2, 2), 20);
    EXPECT_DOUBLE_EQ(coded_level_step(5, 16, 2, 3), 32);
}

}  // namespace
}  // namespace tamr
