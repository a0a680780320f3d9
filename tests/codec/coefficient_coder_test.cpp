#include "tamr/codec/coefficient_coder.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

using Ranks = std::array<std::uint32_t, 3>;

// Codes of mixed magnitudes, as quantized bricks have them: mostly zeros, small values, some at
// the coefficient bound +-(2^30 - 1) (and factor columns that alternate between the bounds, the
// largest row deltas there are).
std::int32_t random_code(std::mt19937_64& engine) {
    const unsigned kind = unsigned(engine() % 20);
    const auto sign = [&](std::int64_t m) { return static_cast<std::int32_t>(engine() % 2 ? m : -m); };
    if (kind < 12) return 0;
    if (kind < 17) return sign(1 + std::int64_t(engine() % 8));
    if (kind < 19) return sign(1 + std::int64_t(engine() % kMaxCoefficientCode));
    return sign(kMaxCoefficientCode);
}

QuantizedTucker random_quantized(const Ranks& dims, const Ranks& ranks, std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    QuantizedTucker q;
    q.dims = dims;
    q.ranks = ranks;
    q.allocate();
    for (auto& c : q.core) c = random_code(engine);
    for (std::size_t n = 0; n < 3 && q.has_factors(); ++n) {
        for (auto& e : q.factor_exponents[n]) e = static_cast<std::uint8_t>(engine() % 256);
        for (auto& f : q.factors[n]) f = random_code(engine);
        // One column of alternating extremes: row deltas of 2^31 - 2.
        if (ranks[n] > 1)
            for (std::size_t row = 0; row < dims[n]; ++row)
                q.factors[n][dims[n] + row] = static_cast<std::int32_t>(row % 2 ? kMaxCoefficientCode : -kMaxCoefficientCode);
        // One smooth column, which the row-delta predictor suits.
        for (std::size_t row = 0; row < dims[n]; ++row) q.factors[n][row] = static_cast<std::int32_t>(1000 + 37 * row);
    }
    q.core[0] = static_cast<std::int32_t>(kMaxCoefficientCode);
    return q;
}

struct Case {
    Ranks dims, ranks;
};

// With factors (dims != 0) and core-only (dims 0), ranks equal, differing and at the extremes.
const Case kCases[] = {
    {{8, 6, 9}, {5, 3, 7}},    {{12, 12, 12}, {1, 1, 1}},  {{16, 16, 16}, {16, 16, 16}}, {{20, 5, 7}, {2, 5, 6}},
    {{0, 0, 0}, {5, 3, 7}},    {{0, 0, 0}, {1, 1, 1}},     {{0, 0, 0}, {16, 16, 16}},    {{0, 0, 0}, {9, 1, 4}},
};

QuantizedTucker decode(std::span<const unsigned char> bytes, const QuantizedTucker& like, std::size_t shells) {
    QuantizedTucker q;
    q.dims = like.dims;
    q.ranks = like.ranks;
    decode_coefficients(bytes, q, shells, "test brick");
    return q;
}

bool same_codes(const QuantizedTucker& a, const QuantizedTucker& b) {
    return a.core == b.core && a.factors == b.factors && a.factor_exponents == b.factor_exponents;
}

std::string name(const Case& c) {
    return "dims " + std::to_string(c.dims[0]) + "x" + std::to_string(c.dims[1]) + "x" + std::to_string(c.dims[2]) + ", ranks " +
           std::to_string(c.ranks[0]) + "," + std::to_string(c.ranks[1]) + "," + std::to_string(c.ranks[2]);
}

TEST(CoefficientCoder, MixedMagnitudeCodesRoundTripExactly) {
    for (const Case& c : kCases)
        for (std::uint64_t seed : {1u, 2u, 3u}) {
            const QuantizedTucker q = random_quantized(c.dims, c.ranks, seed);
            const auto bytes = encode_coefficients(q);
            const QuantizedTucker back = decode(bytes, q, std::size_t(-1));
            EXPECT_EQ(back.core, q.core) << name(c) << ", seed " << seed;
            EXPECT_EQ(back.factors, q.factors) << name(c) << ", seed " << seed;
            EXPECT_EQ(back.factor_exponents, q.factor_exponents) << name(c) << ", seed " << seed;
            // Asking for more shells than there are is a full decode.
            const std::size_t all = *std::max_element(c.ranks.begin(), c.ranks.end());
            EXPECT_TRUE(same_codes(decode(bytes, q, all), q)) << name(c);
            EXPECT_TRUE(same_codes(decode(bytes, q, all + 5), q)) << name(c);
        }
}

// coded_bits counts the encoder's own decisions: the parts add up to the stream (within the
// coder's flush bytes), each number is counted in its part, and the core's bits do not depend on
// the factors (their models are apart).
TEST(CoefficientCoder, CodedBitsAddUpToTheStreamAndSplitByPart) {
    for (const Case& c : kCases) {
        const QuantizedTucker q = random_quantized(c.dims, c.ranks, 21);
        const CodedBits b = coded_bits(q);
        const double bytes = (b.factor_steps + b.factor_values + b.core_zeros + b.core_values) / 8;
        const double stream = double(encode_coefficients(q).size());
        EXPECT_LE(bytes, stream) << name(c);
        EXPECT_GT(bytes, stream - 6) << name(c);
        EXPECT_EQ(b.core_numbers, q.core.size()) << name(c);
        EXPECT_EQ(b.core_zero_count, std::uint64_t(std::count(q.core.begin(), q.core.end(), 0))) << name(c);
        std::uint64_t factor_numbers = 0;
        for (const auto& u : q.factors) factor_numbers += u.size();
        EXPECT_EQ(b.factor_numbers, factor_numbers) << name(c);
        EXPECT_EQ(q.has_factors(), b.factor_values > 0) << name(c);
        // Zeros are cheap next to the other codes of random magnitude.
        if (b.core_zero_count > 0 && b.core_zero_count < b.core_numbers)
            EXPECT_LT(b.core_zeros / double(b.core_zero_count), b.core_values / double(b.core_numbers - b.core_zero_count)) << name(c);
        if (!q.has_factors()) continue;
        QuantizedTucker other = q;
        for (auto& u : other.factors) std::fill(u.begin(), u.end(), 0);
        const CodedBits o = coded_bits(other);
        EXPECT_EQ(o.core_zeros, b.core_zeros) << name(c);
        EXPECT_EQ(o.core_values, b.core_values) << name(c);
        EXPECT_LT(o.factor_values, b.factor_values) << name(c);
    }
}

// A core as the step quantizer sees it, in units of the step: magnitudes falling off with
// i + j + k (a Laplacian of scale 8 at the corner), so that many codes sit near a rounding edge.
std::vector<double> decaying_core(const Ranks& r, std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    std::exponential_distribution<double> laplace(1.0);
    std::vector<double> y(std::size_t(r[0]) * r[1] * r[2]);
    for (std::size_t k = 0; k < r[2]; ++k)
        for (std::size_t j = 0; j < r[1]; ++j)
            for (std::size_t i = 0; i < r[0]; ++i) {
                const double scale = 8.0 / (1.0 + 0.5 * double(i + j + k));
                y[i + r[0] * (j + r[1] * k)] = (engine() % 2 ? 1 : -1) * scale * laplace(engine);
            }
    return y;
}

// (|y| - |c|)² summed, and lambda times the core's coded bits: what optimize_core_codes lowers.
double rate_distortion_cost(const QuantizedTucker& q, const std::vector<double>& y, double lambda) {
    double squared = 0;
    for (std::size_t i = 0; i < y.size(); ++i) squared += (std::fabs(y[i]) - std::abs(q.core[i])) * (std::fabs(y[i]) - std::abs(q.core[i]));
    const CodedBits b = coded_bits(q);
    return squared + lambda * (b.core_zeros + b.core_values);
}

TEST(CoefficientCoder, OptimizedCoreCodesLowerTheErrorPlusWeightedBits) {
    for (std::uint64_t seed : {1, 2, 3}) {
        const Ranks r{12, 10, 9};
        const std::vector<double> y = decaying_core(r, seed);
        QuantizedTucker rounded;
        rounded.ranks = r;
        rounded.allocate();
        for (std::size_t i = 0; i < y.size(); ++i) rounded.core[i] = static_cast<std::int32_t>(std::lround(y[i]));
        QuantizedTucker same = rounded;
        optimize_core_codes(same, y, 0);
        EXPECT_EQ(same.core, rounded.core) << "seed " << seed << ": lambda 0 keeps the rounded codes";
        std::size_t previous_bytes = encode_coefficients(rounded).size();
        for (double lambda : {0.06, 0.12, 0.5}) {
            QuantizedTucker q = rounded;
            optimize_core_codes(q, y, lambda);
            std::size_t moved = 0;
            for (std::size_t i = 0; i < y.size(); ++i) {
                const std::int32_t c = q.core[i], was = rounded.core[i];
                ASSERT_TRUE(c == was || c == 0 || c == was - (was > 0 ? 1 : -1)) << "seed " << seed << ", entry " << i;
                moved += c != was;
            }
            EXPECT_GT(moved, 0u) << "seed " << seed << ", lambda " << lambda;
            EXPECT_LT(rate_distortion_cost(q, y, lambda), rate_distortion_cost(rounded, y, lambda)) << "seed " << seed << ", lambda " << lambda;
            const auto bytes = encode_coefficients(q);
            EXPECT_LT(bytes.size(), previous_bytes) << "seed " << seed << ", lambda " << lambda << ": a larger weight, fewer bits";
            previous_bytes = bytes.size();
            EXPECT_TRUE(same_codes(decode(bytes, q, std::size_t(-1)), q)) << "seed " << seed;
        }
    }
}

TEST(CoefficientCoder, AllZeroCodesCostFewBytes) {
    QuantizedTucker q;
    q.dims = {16, 16, 16};
    q.ranks = {16, 16, 16};
    q.allocate();
    const auto bytes = encode_coefficients(q);
    // 4096 core zeros and 768 factor zeros: well under a tenth of a bit each.
    EXPECT_LT(bytes.size(), 80u);
    EXPECT_TRUE(same_codes(decode(bytes, q, std::size_t(-1)), q));
}

TEST(CoefficientCoder, LeadingShellsDecodeTheLeadingBlockExactlyAndZerosElsewhere) {
    for (const Case& c : kCases) {
        const QuantizedTucker q = random_quantized(c.dims, c.ranks, 11);
        const auto bytes = encode_coefficients(q);
        const std::size_t all = *std::max_element(c.ranks.begin(), c.ranks.end());
        for (std::size_t k = 1; k < all; ++k) {
            const QuantizedTucker p = decode(bytes, q, k);
            const auto& r = c.ranks;
            for (std::size_t z = 0; z < r[2]; ++z)
                for (std::size_t y = 0; y < r[1]; ++y)
                    for (std::size_t x = 0; x < r[0]; ++x) {
                        const std::size_t at = x + r[0] * (y + std::size_t(r[1]) * z);
                        const bool inside = x < k && y < k && z < k;
                        ASSERT_EQ(p.core[at], inside ? q.core[at] : 0)
                            << name(c) << ", shells " << k << ", core (" << x << "," << y << "," << z << ")";
                    }
            for (std::size_t n = 0; n < 3 && q.has_factors(); ++n)
                for (std::size_t col = 0; col < r[n]; ++col) {
                    const bool inside = col < k;
                    ASSERT_EQ(p.factor_exponents[n][col], inside ? q.factor_exponents[n][col] : 0) << name(c) << ", shells " << k;
                    for (std::size_t row = 0; row < c.dims[n]; ++row) {
                        const std::size_t at = row + std::size_t(c.dims[n]) * col;
                        ASSERT_EQ(p.factors[n][at], inside ? q.factors[n][at] : 0)
                            << name(c) << ", shells " << k << ", factor " << n << " (" << row << "," << col << ")";
                    }
                }
        }
    }
}

TEST(CoefficientCoder, LeadingShellsDecodeFromTheirPrefixAlone) {
    // Shell order makes rank K a prefix: decoding K shells reads no byte far beyond it, so a
    // stream cut well after the point where K shells end still gives the block.
    const QuantizedTucker q = random_quantized({16, 16, 16}, {16, 16, 16}, 5);
    const auto bytes = encode_coefficients(q);
    QuantizedTucker head = q;
    for (std::size_t n = 0; n < 3; ++n) {
        std::fill(head.factors[n].begin() + 16 * 4, head.factors[n].end(), 0);
        std::fill(head.factor_exponents[n].begin() + 4, head.factor_exponents[n].end(), 0);
    }
    for (std::size_t z = 0; z < 16; ++z)
        for (std::size_t y = 0; y < 16; ++y)
            for (std::size_t x = 0; x < 16; ++x)
                if (x >= 4 || y >= 4 || z >= 4) head.core[x + 16 * (y + 16 * z)] = 0;
    const auto head_bytes = encode_coefficients([&] {
        QuantizedTucker h = head;
        h.ranks = {4, 4, 4};
        h.allocate();
        for (std::size_t n = 0; n < 3; ++n) {
            std::copy(head.factors[n].begin(), head.factors[n].begin() + 16 * 4, h.factors[n].begin());
            std::copy(head.factor_exponents[n].begin(), head.factor_exponents[n].begin() + 4, h.factor_exponents[n].begin());
        }
        for (std::size_t z = 0; z < 4; ++z)
            for (std::size_t y = 0; y < 4; ++y)
                for (std::size_t x = 0; x < 4; ++x) h.core[x + 4 * (y + 4 * z)] = q.core[x + 16 * (y + 16 * z)];
        return h;
    }());
    // The 4-shell prefix is about as long as a stream of those codes alone.
    ASSERT_LT(head_bytes.size() + 64, bytes.size());
    const std::vector<unsigned char> prefix(bytes.begin(), bytes.begin() + std::ptrdiff_t(head_bytes.size() + 16));
    EXPECT_TRUE(same_codes(decode(prefix, q, 4), head));
}

TEST(CoefficientCoder, TruncatedStreamsAreRejected) {
    for (const Case& c : kCases) {
        const QuantizedTucker q = random_quantized(c.dims, c.ranks, 7);
        const auto bytes = encode_coefficients(q);
        for (std::size_t cut : {std::size_t{1}, std::size_t{2}, std::size_t{4}, bytes.size() / 2, bytes.size() - 1, bytes.size()}) {
            if (cut > bytes.size()) continue;
            const std::vector<unsigned char> shorter(bytes.begin(), bytes.end() - std::ptrdiff_t(cut));
            try {
                decode(shorter, q, std::size_t(-1));
                ADD_FAILURE() << name(c) << ": " << cut << " of " << bytes.size() << " bytes dropped, accepted";
            } catch (const FormatError& e) {
                EXPECT_NE(std::string(e.what()).find("test brick"), std::string::npos) << e.what();
            }
        }
        // Bytes after the stream are an error too (a full decode consumes it exactly).
        auto longer = bytes;
        longer.push_back(0);
        EXPECT_THROW(decode(longer, q, std::size_t(-1)), FormatError) << name(c);
    }
}

TEST(CoefficientCoder, CorruptStreamsThrowOrDecodeOtherCodes) {
    // Flipped bits in any byte but the first (the coder's carry byte: see the report) and the
    // last four (the flush, whose low bits the decoder does not need): a range coder has no
    // checksum, but a changed byte moves the code value out of the final interval, so the
    // decoded codes differ or the stream does not parse.
    for (const Case& c : kCases) {
        const QuantizedTucker q = random_quantized(c.dims, c.ranks, 9);
        const auto bytes = encode_coefficients(q);
        std::mt19937_64 engine(31);
        ASSERT_GT(bytes.size(), 6u);
        for (int trial = 0; trial < 60; ++trial) {
            auto bad = bytes;
            const std::size_t at = 1 + std::size_t(engine() % (bytes.size() - 5));
            bad[at] ^= static_cast<unsigned char>(1u << (engine() % 8));
            try {
                const QuantizedTucker back = decode(bad, q, std::size_t(-1));
                EXPECT_FALSE(same_codes(back, q)) << name(c) << ": byte " << at << " of " << bytes.size() << " flipped, same codes";
            } catch (const FormatError&) {
            }
        }
        // Random garbage of the right length never crashes either.
        for (int trial = 0; trial < 20; ++trial) {
            std::vector<unsigned char> garbage(bytes.size());
            for (auto& b : garbage) b = static_cast<unsigned char>(engine());
            try {
                decode(garbage, q, std::size_t(-1));
            } catch (const FormatError&) {
            }
        }
    }
}

}  // namespace
}  // namespace tamr
