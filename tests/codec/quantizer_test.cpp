#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "tamr/codec/bit_packing.hpp"
#include "tamr/codec/linear_quantizer.hpp"
#include "tamr/codec/log_quantizer.hpp"

namespace tamr {
namespace {

std::vector<float> mixed_values(std::size_t n, double scale, std::uint64_t seed) {
    std::mt19937_64 e(seed);
    std::normal_distribution<double> normal(0, 1);
    std::vector<float> v(n);
    // Heavy tailed like a core: most near zero, a few large.
    for (auto& x : v) x = static_cast<float>(scale * normal(e) * std::exp(2 * normal(e)));
    return v;
}

TEST(LinearQuantizer, ErrorIsAtMostHalfAStepAndTheEndsAreExact) {
    for (unsigned bits : {8u, 12u, 16u}) {
        const auto v = mixed_values(5000, 0.3, bits);
        const LinearQuantizer q = LinearQuantizer::fit(v, bits);
        for (float x : v) EXPECT_LE(std::abs(double(q.dequantize(q.quantize(x))) - x), q.step() / 2 * (1 + 1e-5) + 1e-7);
        EXPECT_EQ(q.quantize(q.min), 0u);
        EXPECT_EQ(q.quantize(q.max), q.levels());
        EXPECT_FLOAT_EQ(q.dequantize(q.levels()), q.max);
    }
}

TEST(LinearQuantizer, ConstantAndEmptyInputsDecodeExactly) {
    const std::vector<float> same(10, 2.5f);
    const LinearQuantizer q = LinearQuantizer::fit(same, 8);
    EXPECT_EQ(q.quantize(2.5f), 0u);
    EXPECT_EQ(q.dequantize(0), 2.5f);
    const LinearQuantizer empty = LinearQuantizer::fit({}, 8);
    EXPECT_EQ(empty.dequantize(empty.quantize(1.f)), 0.f);
}

TEST(LogQuantizer, ErrorMeetsTheLogDomainBoundWithSignsAndZeros) {
    for (unsigned bits : {8u, 12u, 16u})
        for (float delta : {1.0f, 1e-3f, 50.f})
            for (double scale : {1e-3, 1.0, 3000.0}) {
                const auto v = mixed_values(3000, scale, bits + 7);
                const LogQuantizer q = LogQuantizer::fit(v, bits, delta);
                const double h = q.log_bound();
                for (float x : v) {
                    const float y = q.dequantize(q.quantize(x));
                    if (y != 0) EXPECT_EQ(std::signbit(x), std::signbit(y)) << x;
                    const double ratio = std::log2((1 + std::abs(double(y)) / delta) / (1 + std::abs(double(x)) / delta));
                    EXPECT_LE(std::abs(ratio), h * (1 + 1e-4) + 1e-9) << "x " << x << " bits " << bits;
                }
                EXPECT_EQ(q.dequantize(q.quantize(0.f)), 0.f);
                EXPECT_EQ(q.dequantize(q.quantize(-0.f)), 0.f);
                EXPECT_NEAR(q.dequantize(q.quantize(q.max_abs)), q.max_abs, 1e-4 * q.max_abs);
            }
}

TEST(LogQuantizer, ZeroCoreAndExtremeRangesStayFinite) {
    const std::vector<float> zeros(100, 0.f);
    const LogQuantizer z = LogQuantizer::fit(zeros, 8);
    for (float x : zeros) EXPECT_EQ(z.dequantize(z.quantize(x)), 0.f);
    const std::vector<float> extreme = {std::numeric_limits<float>::max() / 4, -1e-30f, 1e30f, -3e37f};
    const LogQuantizer e = LogQuantizer::fit(extreme, 16);
    for (float x : extreme) EXPECT_TRUE(std::isfinite(e.dequantize(e.quantize(x))));
}

TEST(LogQuantizer, BestDeltaIsNeverWorseThanEquation52) {
    for (double scale : {1e-3, 1.0, 1000.0}) {
        const auto v = mixed_values(4000, scale, 3);
        const LogQuantizer plain = LogQuantizer::fit(v, 8);
        const LogQuantizer best = LogQuantizer::fit_best_delta(v, 8);
        EXPECT_LE(squared_error(best, v), squared_error(plain, v) * (1 + 1e-9)) << scale;
    }
}

TEST(BitPacking, EveryWidthRoundTripsOddCounts) {
    for (unsigned bits : {8u, 12u, 16u}) {
        std::vector<std::uint32_t> codes;
        for (std::uint32_t i = 0; i < 101; ++i) codes.push_back((i * 2654435761u) & ((1u << bits) - 1));
        std::vector<unsigned char> packed;
        pack_codes(codes, bits, packed);
        EXPECT_EQ(packed.size(), packed_size(codes.size(), bits));
        for (std::size_t i = 0; i < codes.size(); ++i) EXPECT_EQ(unpack_code(packed.data(), i, bits), codes[i]);
    }
}

}  // namespace
}  // namespace tamr
