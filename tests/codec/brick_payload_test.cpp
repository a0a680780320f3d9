#include "tamr/codec/brick_payload.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "support/planted.hpp"
#include "tamr/tucker/hooi.hpp"

namespace tamr {
namespace {

// A realistic brick model: HOOI of a smooth 16^3 block at rank 8.
TuckerModel<float> brick_model() {
    Tensor<float> a = Tensor<float>::from(test::planted_tensor<double>(Shape{16, 16, 16}, {8, 8, 8}, 4).view());
    for (auto& x : a.values()) x = 1000.f * x + 0.5f;
    HooiOptions options;
    options.max_iterations = 3;
    return hooi<float>(a.view(), std::vector<std::size_t>{8, 8, 8}, options).model;
}

const char* kSchemes[] = {"U:32 B:32",       "U:16lin B:8log+", "U:16lin B:8log", "U:8lin B:8lin",   "U:16lin B:12log",
                          "U:16lin B:16lin", "U:8lin B:8log+",  "U:16lin B:8logs+", "U:16lin B:16log+", "U:8lin B:12lin+"};

TEST(BrickPayload, EverySchemeRoundTripsWithinItsQuantizationError) {
    const TuckerModel<float> m = brick_model();
    for (const char* name : kSchemes)
        for (bool lossless : {false, true}) {
            const QuantizationScheme s = parse_quantization_scheme(name);
            const auto bytes = encode_brick(m, s, {lossless, 3});
            const BrickPayload p = BrickPayload::parse(bytes);
            EXPECT_EQ(p.scheme(), s) << name;
            EXPECT_EQ(p.ranks(), (std::array<std::uint32_t, 3>{8, 8, 8}));
            EXPECT_EQ(p.dims(), (std::array<std::uint32_t, 3>{16, 16, 16}));
            const TuckerModel<float> d = p.model();
            // Factors: float exact, else half a step of the shared range.
            double factor_error = 0;
            for (std::size_t n = 0; n < 3; ++n)
                factor_error = std::max(factor_error, test::max_abs_difference<float>(d.factors[n].view(), m.factors[n].view()));
            if (s.factor_bits == 32) EXPECT_EQ(factor_error, 0.0) << name;
            else EXPECT_LE(factor_error, 2.0 / ((1 << s.factor_bits) - 1) / 2 * 1.001) << name;
            if (s.core == CoreQuantization::float32) {
                EXPECT_EQ(test::max_abs_difference<float>(d.core.view(), m.core.view()), 0.0) << name;
            }
            if (s.hot_corner) EXPECT_EQ(d.core(0, 0, 0), m.core(0, 0, 0)) << name;
            // Dequantized values relate to the codes in the stated way (sign kept).
            for (std::size_t i = 1; i < m.core.numel(); ++i)
                if (d.core.data()[i] != 0 && m.core.data()[i] != 0 && s.core != CoreQuantization::linear)
                    ASSERT_EQ(std::signbit(d.core.data()[i]), std::signbit(m.core.data()[i])) << name;
        }
}

TEST(BrickPayload, MoreBitsGiveSmallerErrorsAndTheHotCornerHelps) {
    const TuckerModel<float> m = brick_model();
    auto core_error = [&](const char* name) {
        const auto bytes = encode_brick(m, parse_quantization_scheme(name));
        const TuckerModel<float> d = BrickPayload::parse(bytes).model();
        double sum = 0;
        for (std::size_t i = 0; i < m.core.numel(); ++i) {
            const double e = double(d.core.data()[i]) - m.core.data()[i];
            sum += e * e;
        }
        return std::sqrt(sum);
    };
    EXPECT_LT(core_error("U:16lin B:12log"), core_error("U:16lin B:8log"));
    EXPECT_LT(core_error("U:16lin B:16lin"), core_error("U:16lin B:8lin"));
    EXPECT_LT(core_error("U:16lin B:8log+"), core_error("U:16lin B:8log"));
    EXPECT_LE(core_error("U:16lin B:8logs+"), core_error("U:16lin B:8log+") * (1 + 1e-6));
}

TEST(BrickPayload, LeadingBlocksAndCoreOnlyPayloads) {
    const TuckerModel<float> m = brick_model();
    const auto bytes = encode_brick(m, parse_quantization_scheme("U:32 B:32"));
    const BrickPayload p = BrickPayload::parse(bytes);
    std::vector<float> block(3 * 2 * 4);
    p.core({3, 2, 4}, block.data());
    EXPECT_EQ(block[2 + 3 * (1 + 2 * 3)], m.core(2, 1, 3));
    std::vector<float> u(16 * 5);
    p.factor(1, 5, u.data());
    EXPECT_EQ(u[7 + 16 * 4], m.factors[1](7, 4));
    const BaseReference base{2, {1, 3, 5}};
    const auto core_bytes = encode_core(m.core, {76, 76, 76}, parse_quantization_scheme("B:8log+"), base);
    const BrickPayload c = BrickPayload::parse(core_bytes);
    EXPECT_EQ(c.kind(), PayloadKind::core_only);
    EXPECT_EQ(c.base(), base);
    EXPECT_EQ(c.model().factors.size(), 0u);
    EXPECT_THROW(c.factor(0, 1, u.data()), InvalidArgument);
    EXPECT_THROW(p.core({9, 1, 1}, block.data()), InvalidArgument);
}

TEST(BrickPayload, TruncatedAndInconsistentPayloadsAreRejected) {
    // Most core entries zero, so the zstd stage pays off and is kept.
    TuckerModel<float> m = brick_model();
    for (std::size_t i = 64; i < m.core.numel(); ++i) m.core.data()[i] = 0;
    const auto bytes = encode_brick(m, default_quantization_scheme(), {true, 3});
    ASSERT_TRUE(BrickPayload::parse(bytes).lossless());
    auto expect_rejected = [](std::vector<unsigned char> b, const std::string& fragment) {
        try {
            BrickPayload::parse(b, "brick 7");
            ADD_FAILURE() << "accepted; expected '" << fragment << "'";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find("brick 7"), std::string::npos);
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    expect_rejected(std::vector<unsigned char>(bytes.begin(), bytes.begin() + 20), "shorter than");
    expect_rejected(std::vector<unsigned char>(bytes.begin(), bytes.end() - 1), "body bytes");
    auto magic = bytes;
    magic[0] = 'X';
    expect_rejected(magic, "magic");
    auto version = bytes;
    version[4] = 9;
    expect_rejected(version, "version");
    auto bits = bytes;
    bits[9] = 7;
    expect_rejected(bits, "core bits");
    auto rank = bytes;
    rank[24] = 40;  // rank of mode 1 above its dim 16
    expect_rejected(rank, "rank 40");
    auto body = bytes;
    body[body.size() - 3] ^= 0xff;
    expect_rejected(body, "zstd");
    auto range = bytes;
    const float nan = std::nanf("");
    std::memcpy(range.data() + 36, &nan, 4);
    expect_rejected(range, "factor range");
}

}  // namespace
}  // namespace tamr
