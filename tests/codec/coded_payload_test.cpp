// Coded (rate–distortion, version 2) brick payloads: encode_coded, then BrickPayload::parse.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"
#include "tamr/tucker/hosvd.hpp"

namespace tamr {
namespace {

// A smooth brick of the given dims (values ~[0, 100]) and its full-rank HOSVD.
TuckerModel<float> brick_model(const Shape& dims, std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    std::uniform_real_distribution<double> u(0, 1);
    const double kx = 0.3 * u(engine), ky = 0.4 * u(engine), kz = 0.2 * u(engine), phase = 6 * u(engine);
    std::normal_distribution<double> noise(0, 0.02);
    Tensor<float> t(dims);
    for (std::size_t z = 0; z < dims[2]; ++z)
        for (std::size_t y = 0; y < dims[1]; ++y)
            for (std::size_t x = 0; x < dims[0]; ++x)
                t(x, y, z) = static_cast<float>(50 + 30 * std::sin(kx * x + ky * y * y / 8 + phase) * std::cos(kz * z) +
                                                0.1 * x * y / (1.0 + z) + noise(engine));
    const std::vector<std::size_t> full{dims[0], dims[1], dims[2]};
    return hosvd<float>(t.view(), full, ModeSolver::eig);
}

void expect_bit_equal(const Tensor<float>& got, const Tensor<float>& want, const std::string& what) {
    ASSERT_EQ(got.shape(), want.shape()) << what;
    for (std::size_t i = 0; i < want.numel(); ++i)
        ASSERT_EQ(std::bit_cast<std::uint32_t>(got.data()[i]), std::bit_cast<std::uint32_t>(want.data()[i]))
            << what << " entry " << i << ": " << got.data()[i] << " instead of " << want.data()[i];
}

std::array<std::uint32_t, 3> u32(const Shape& s) {
    return {static_cast<std::uint32_t>(s[0]), static_cast<std::uint32_t>(s[1]), static_cast<std::uint32_t>(s[2])};
}

const Shape kDims[] = {Shape{16, 16, 16}, Shape{12, 9, 14}, Shape{20, 6, 11}};
const float kSteps[] = {0.01f, 0.1f, 1.0f};

TEST(CodedPayload, ModelOneDecodesToTheDequantizedCodesExactly) {
    for (const Shape& dims : kDims)
        for (float step : kSteps) {
            const QuantizedTucker q = quantize_with_step(brick_model(dims, 3), {step});
            ASSERT_GT(q.ranks[0], 0u);
            const auto bytes = encode_coded(q, step, q.dims);
            const BrickPayload p = BrickPayload::parse(bytes, "coded brick");
            EXPECT_TRUE(p.coded());
            EXPECT_EQ(p.step(), step);
            EXPECT_EQ(p.kind(), PayloadKind::factors_and_core);
            EXPECT_EQ(p.dims(), u32(dims));
            EXPECT_EQ(p.ranks(), q.ranks);
            const TuckerModel<float> want = dequantize(q, step);
            const TuckerModel<float> got = p.model();
            ASSERT_EQ(got.factors.size(), 3u);
            const std::string what = "step " + std::to_string(step);
            expect_bit_equal(got.core, want.core, what + " core");
            for (std::size_t n = 0; n < 3; ++n) expect_bit_equal(got.factors[n], want.factors[n], what + " factor " + std::to_string(n));
            // The accessors a decoder uses agree with the model.
            std::vector<float> column(dims[1] * q.ranks[1]);
            p.factor(1, q.ranks[1], column.data());
            EXPECT_EQ(std::memcmp(column.data(), want.factors[1].data(), 4 * column.size()), 0);
        }
}

TEST(CodedPayload, ModelTwoKeepsTheBrickDimsAndTheBaseReference) {
    TuckerModel<float> core_only;
    core_only.core = brick_model(Shape{12, 10, 14}, 5).core;
    const float step = 0.05f;
    const QuantizedTucker q = quantize_with_step(core_only, {step});
    ASSERT_FALSE(q.has_factors());
    const BaseReference base{3, {1, 4, 2}};
    const std::array<std::uint32_t, 3> brick_dims{20, 20, 24};
    const auto bytes = encode_coded(q, step, brick_dims, base);
    const BrickPayload p = BrickPayload::parse(bytes);
    EXPECT_TRUE(p.coded());
    EXPECT_EQ(p.kind(), PayloadKind::core_only);
    EXPECT_EQ(p.step(), step);
    EXPECT_EQ(p.base(), base);
    EXPECT_EQ(p.dims(), brick_dims);
    EXPECT_EQ(p.ranks(), q.ranks);
    const TuckerModel<float> got = p.model();
    EXPECT_TRUE(got.factors.empty());
    expect_bit_equal(got.core, dequantize(q, step).core, "core");
    std::vector<float> u(20);
    EXPECT_THROW(p.factor(0, 1, u.data()), InvalidArgument);
}

TEST(CodedPayload, LeadingShellsDecodeTheLeadingBlockExactly) {
    const QuantizedTucker q = quantize_with_step(brick_model(Shape{16, 16, 16}, 7), {0.01f});
    const auto& r = q.ranks;
    ASSERT_GE(*std::min_element(r.begin(), r.end()), 6u);
    const auto bytes = encode_coded(q, 0.01f, q.dims);
    const TuckerModel<float> full = dequantize(q, 0.01f);
    for (std::size_t k : {1u, 2u, 5u}) {
        PayloadLimits limits;
        limits.shells = k;
        const BrickPayload p = BrickPayload::parse(bytes, "coded brick", limits);
        const std::array<std::size_t, 3> kn{std::min<std::size_t>(k, r[0]), std::min<std::size_t>(k, r[1]), std::min<std::size_t>(k, r[2])};
        std::vector<float> block(kn[0] * kn[1] * kn[2]);
        p.core(kn, block.data());
        for (std::size_t z = 0; z < kn[2]; ++z)
            for (std::size_t y = 0; y < kn[1]; ++y)
                for (std::size_t x = 0; x < kn[0]; ++x)
                    ASSERT_EQ(block[x + kn[0] * (y + kn[1] * z)], full.core(x, y, z)) << "shells " << k;
        for (std::size_t n = 0; n < 3; ++n) {
            std::vector<float> u(16 * kn[n]);
            p.factor(n, kn[n], u.data());
            EXPECT_EQ(std::memcmp(u.data(), full.factors[n].data(), 4 * u.size()), 0) << "shells " << k << " factor " << n;
        }
        // What lies beyond the shells was not decoded: zeros.
        const TuckerModel<float> m = p.model();
        for (std::size_t z = 0; z < r[2]; ++z)
            for (std::size_t y = 0; y < r[1]; ++y)
                for (std::size_t x = 0; x < r[0]; ++x)
                    if (x >= k || y >= k || z >= k) ASSERT_EQ(m.core(x, y, z), 0.f) << "shells " << k;
    }
}

TEST(CodedPayload, ClaimedDimsAboveTheLimitAreRefusedBeforeDecoding) {
    const QuantizedTucker q = quantize_with_step(brick_model(Shape{16, 16, 16}, 9), {0.1f});
    auto bytes = encode_coded(q, 0.1f, q.dims);
    // The body scrambled: a limit below the dims must name the dims, not the body.
    for (std::size_t i = 44; i < bytes.size(); ++i) bytes[i] ^= 0xa5;
    PayloadLimits limits;
    limits.max_edge = 15;
    try {
        BrickPayload::parse(bytes, "brick 3", limits);
        ADD_FAILURE() << "accepted dims 16 under max_edge 15";
    } catch (const FormatError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("brick 3"), std::string::npos) << m;
        EXPECT_NE(m.find("dim 16"), std::string::npos) << m;
    }
    limits.max_edge = 16;
    EXPECT_THROW(BrickPayload::parse(bytes, "brick 3", limits), FormatError);  // now the body
    // A header claiming 65535^3 with a tiny body is refused by the default limit.
    auto bomb = encode_coded(q, 0.1f, q.dims);
    for (std::size_t n = 0; n < 3; ++n) bomb[8 + 2 * n] = bomb[9 + 2 * n] = 0xff;
    EXPECT_THROW(BrickPayload::parse(bomb, "bomb"), FormatError);
}

TEST(CodedPayload, TruncatedInconsistentAndCorruptPayloadsAreRejected) {
    const QuantizedTucker q = quantize_with_step(brick_model(Shape{12, 9, 14}, 11), {0.05f});
    const auto bytes = encode_coded(q, 0.05f, q.dims);
    const TuckerModel<float> want = dequantize(q, 0.05f);
    auto rejected = [](const std::vector<unsigned char>& b) {
        try {
            BrickPayload::parse(b, "brick 5");
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find("brick 5"), std::string::npos) << e.what();
            return true;
        }
        return false;
    };
    for (std::size_t keep : {std::size_t{10}, std::size_t{43}, bytes.size() - 1, bytes.size() / 2})
        EXPECT_TRUE(rejected(std::vector<unsigned char>(bytes.begin(), bytes.begin() + std::ptrdiff_t(keep)))) << keep;
    auto kind = bytes;
    kind[6] = 3;
    EXPECT_TRUE(rejected(kind));
    auto flags = bytes;
    flags[7] = 1;
    EXPECT_TRUE(rejected(flags));
    auto rank = bytes;
    rank[14] = 13;  // rank of mode 1 above its dim 12
    rank[15] = 0;
    EXPECT_TRUE(rejected(rank));
    auto zero_rank = bytes;
    zero_rank[16] = zero_rank[17] = 0;
    EXPECT_TRUE(rejected(zero_rank));
    for (float bad : {0.f, -1.f, std::nanf(""), INFINITY}) {
        auto step = bytes;
        std::memcpy(step.data() + 20, &bad, 4);
        EXPECT_TRUE(rejected(step)) << bad;
    }
    // Truncating the body (and fixing its length) is caught by the coefficient decoder.
    auto cut = std::vector<unsigned char>(bytes.begin(), bytes.end() - 3);
    const auto body = static_cast<std::uint32_t>(cut.size() - 44);
    std::memcpy(cut.data() + 40, &body, 4);
    EXPECT_TRUE(rejected(cut));
    // A flipped body byte: rejected or a different model, never a crash.
    std::mt19937_64 engine(3);
    for (int trial = 0; trial < 40; ++trial) {
        auto bad = bytes;
        const std::size_t at = 45 + std::size_t(engine() % (bytes.size() - 45 - 4));
        bad[at] ^= static_cast<unsigned char>(1u << (engine() % 8));
        if (rejected(bad)) continue;
        const TuckerModel<float> got = BrickPayload::parse(bad).model();
        bool same = std::memcmp(got.core.data(), want.core.data(), 4 * want.core.numel()) == 0;
        for (std::size_t n = 0; n < 3; ++n)
            same = same && std::memcmp(got.factors[n].data(), want.factors[n].data(), 4 * want.factors[n].numel()) == 0;
        EXPECT_FALSE(same) << "byte " << at << " flipped, same model";
    }
}

TEST(CodedPayload, EncodingRefusesBadStepsAndRanksAboveTheDims) {
    const QuantizedTucker q = quantize_with_step(brick_model(Shape{12, 9, 14}, 13), {0.05f});
    EXPECT_THROW(encode_coded(q, 0.f, q.dims), InvalidArgument);
    EXPECT_THROW(encode_coded(q, std::nanf(""), q.dims), InvalidArgument);
    EXPECT_THROW(encode_coded(q, 0.05f, {12, 9, 15}), InvalidArgument);  // factor rows differ
    QuantizedTucker empty;
    EXPECT_THROW(encode_coded(empty, 0.05f, {12, 9, 14}), InvalidArgument);  // ranks 0: a constant brick
    TuckerModel<float> core_only;
    core_only.core = brick_model(Shape{12, 9, 14}, 13).core;
    const QuantizedTucker c = quantize_with_step(core_only, {0.05f});
    EXPECT_THROW(encode_coded(c, 0.05f, {2, 2, 2}), InvalidArgument);  // ranks above the brick dims
}

}  // namespace
}  // namespace tamr
