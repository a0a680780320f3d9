// Residuals (brick_residual.hpp; docs/decisions.md, "Residuals for a point-wise error bound",
// "Residual contexts"): the stream round-trips every code exactly in both codings and refuses a
// corrupt one, version 2's contexts pay on correlated codes, the codes hold the bound in
// every supported type (the type's ends included), the base is the Tucker reconstruction, and a
// payload carries its residual section through parse and refuses a bad one.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/core/error.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

using Size = std::array<std::uint32_t, 3>;

constexpr ResidualCoding kCodings[] = {ResidualCoding::v1, ResidualCoding::v2};

std::vector<std::int32_t> round_trip(const std::vector<std::int32_t>& codes, const Size& size, const std::vector<float>& base,
                                     const BrickFloor& floor, ResidualCoding coding, float step = 3.f) {
    const std::vector<unsigned char> bytes = encode_residual(codes, size, base, floor, step, coding);
    std::vector<std::int32_t> back;
    decode_residual(bytes, size, base, floor, step, coding, back, "test");
    return back;
}

TEST(BrickResidual, TheStreamRoundTripsEveryCodeExactly) {
    std::mt19937 rng(5);
    const Size size{7, 5, 3};
    const std::size_t n = 7 * 5 * 3;
    std::vector<float> base(n);
    for (float& b : base) b = float(rng() % 3) * float(1 + rng() % 500);  // some at the floor's value 0, heights of every bin
    const BrickFloor floor{true, 0.f, 0.5f};
    std::vector<std::vector<std::int32_t>> cases;
    cases.emplace_back(n, 0);                                   // all zeros
    cases.emplace_back(n, -3);                                  // all equal
    cases.emplace_back(n, std::int32_t(kMaxCoefficientCode));  // huge
    std::vector<std::int32_t> random(n), mixed(n);
    std::geometric_distribution<int> small(0.4);
    for (std::size_t i = 0; i < n; ++i) {
        random[i] = (rng() & 1 ? 1 : -1) * small(rng);
        mixed[i] = i % 11 == 0 ? std::int32_t(rng() % kMaxCoefficientCode) * (i % 2 ? -1 : 1) : 0;
    }
    cases.push_back(random);
    cases.push_back(mixed);
    for (const ResidualCoding coding : kCodings) {
        for (const auto& codes : cases) {
            EXPECT_EQ(round_trip(codes, size, base, floor, coding), codes);
            EXPECT_EQ(round_trip(codes, size, base, BrickFloor{}, coding, 1e-3f), codes);
        }
        // One voxel.
        EXPECT_EQ(round_trip({-7}, {1, 1, 1}, {2.f}, floor, coding), std::vector<std::int32_t>{-7});
        // Zeros cost a small fraction of a bit each.
        const std::vector<float> flat(8000, 1.f);
        EXPECT_LT(encode_residual(std::vector<std::int32_t>(8000, 0), {20, 20, 20}, flat, floor, 1.f, coding).size(), 8000u / 8 / 20);
        EXPECT_THROW(encode_residual(std::vector<std::int32_t>(n - 1), size, base, floor, 1.f, coding), InvalidArgument);
        EXPECT_THROW(encode_residual(std::vector<std::int32_t>(n), size, base, floor, 0.f, coding), InvalidArgument);  // no step
    }
}

// Version 1 as container version 5 wrote it: the stream of cad9211's encoder for these codes
// (a local build of that commit's coder; the inputs from the LCG below), which today's encoder
// must reproduce byte for byte and its decoder read back (old files keep decoding).
std::uint32_t lcg(std::uint32_t& s) {
    s = s * 1664525u + 1013904223u;
    return s >> 8;
}

TEST(BrickResidual, VersionOneStreamsAreThoseContainerVersionFiveWrote) {
    const Size size{7, 6, 5};
    const std::size_t n = 7 * 6 * 5;
    std::uint32_t s = 12345;
    std::vector<float> base(n);
    std::vector<std::int32_t> codes(n);
    for (std::size_t i = 0; i < n; ++i) {
        base[i] = float((i * 7) % 4);
        const std::uint32_t r = lcg(s);
        codes[i] = r % 5 == 0 ? std::int32_t(r % 301) - 150 : std::int32_t(r % 7) - 3;
    }
    const std::vector<unsigned char> golden{
        0x00, 0xfe, 0x5f, 0xa5, 0xd0, 0xbe, 0xd3, 0xa6, 0xed, 0x41, 0xb5, 0x1f, 0x1d, 0xaf, 0x1f, 0x04,
        0x1d, 0xc3, 0x7d, 0xac, 0xe9, 0x41, 0xf2, 0xe4, 0xc0, 0xd3, 0xbb, 0x5f, 0x59, 0xf4, 0xe2, 0xfe,
        0x1a, 0xc8, 0xd0, 0x87, 0xf9, 0xb0, 0x35, 0x81, 0x3d, 0x8b, 0x4d, 0xbf, 0x46, 0xc3, 0x18, 0x17,
        0xb2, 0x55, 0x37, 0x0e, 0x9b, 0x5c, 0x8e, 0x3e, 0x1c, 0xd6, 0x79, 0x48, 0x99, 0xb1, 0x01, 0xef,
        0x77, 0x43, 0x0f, 0x23, 0x3e, 0x3e, 0x1d, 0x2c, 0x12, 0x89, 0xac, 0x26, 0x5c, 0xb7, 0x9a, 0xbc,
        0x6a, 0x84, 0x79, 0x4e, 0xe3, 0xe8, 0x23, 0xf6, 0x58, 0x2f, 0x2a, 0x8e, 0x70, 0xec, 0xda, 0x01,
        0x64, 0x3f, 0xdc, 0x0c, 0x9f, 0xbc, 0x6a, 0x28, 0x36, 0x0b, 0x56, 0xa2, 0x76, 0xef, 0x92, 0xa3,
        0x99, 0x2e, 0x35, 0x64, 0x1f, 0x38, 0xd9, 0xa3, 0x3d, 0xe6, 0x4d, 0x5d, 0x2e, 0x4c, 0x6b, 0x86,
        0x48, 0x4e, 0xbb, 0x1e, 0x37, 0xff, 0x6f, 0xc0, 0x81, 0x16, 0x4b, 0xb9, 0xb5, 0xa8, 0xeb, 0xd2,
        0xaf, 0x3d, 0xd8, 0x06, 0x69, 0x62, 0x89, 0xaa, 0xa3, 0x2c};
    const BrickFloor floor{true, 0.f, 0.5f};
    EXPECT_EQ(encode_residual(codes, size, base, floor, 1.f, ResidualCoding::v1), golden);
    std::vector<std::int32_t> back;
    decode_residual(golden, size, base, floor, 1.f, ResidualCoding::v1, back, "golden");
    EXPECT_EQ(back, codes);
}

// The codes of a Tucker part's residual are correlated in space (signs in blobs) and larger where
// the base is high (a CT's body against its air). Version 2's contexts see both; version 1's did not.
TEST(BrickResidual, VersionTwoContextsPayOnSpatiallyCorrelatedCodes) {
    std::mt19937 rng(21);
    const Size size{32, 32, 32};
    const std::size_t n = 32 * 32 * 32;
    std::vector<float> base(n);
    std::vector<std::int32_t> codes(n);
    std::normal_distribution<double> noise(0, 1);
    for (std::size_t z = 0, i = 0; z < 32; ++z)
        for (std::size_t y = 0; y < 32; ++y)
            for (std::size_t x = 0; x < 32; ++x, ++i) {
                const bool body = (x - 16.0) * (x - 16.0) + (y - 16.0) * (y - 16.0) < 150;
                base[i] = body ? 120.f : 0.f;
                const double blob = std::sin(0.4 * double(x)) * std::cos(0.3 * double(y) + 0.2 * double(z));  // smooth, signed
                codes[i] = body ? std::int32_t(std::lround(1.5 * blob + 0.6 * noise(rng))) : 0;
            }
    const std::size_t v1 = encode_residual(codes, size, base, {}, 3.f, ResidualCoding::v1).size();
    const std::size_t v2 = encode_residual(codes, size, base, {}, 3.f, ResidualCoding::v2).size();
    EXPECT_LT(double(v2), 0.85 * double(v1)) << v1 << " " << v2;
    EXPECT_EQ(round_trip(codes, size, base, {}, ResidualCoding::v2), codes);
}

TEST(BrickResidual, ACorruptOrTruncatedStreamIsRefused) {
    std::mt19937 rng(9);
    const Size size{9, 9, 9};
    std::vector<float> base(729, 1.f);
    std::vector<std::int32_t> codes(729);
    for (auto& c : codes) c = int(rng() % 7) - 3;
    for (const ResidualCoding coding : kCodings) {
        const std::vector<unsigned char> bytes = encode_residual(codes, size, base, {}, 1.f, coding);
        std::vector<std::int32_t> back;
        std::vector<unsigned char> shorter(bytes.begin(), bytes.end() - 1), longer = bytes;
        longer.push_back(0x5a);
        EXPECT_THROW(decode_residual(shorter, size, base, {}, 1.f, coding, back, "t"), FormatError);
        EXPECT_THROW(decode_residual(longer, size, base, {}, 1.f, coding, back, "t"), FormatError);
        EXPECT_THROW(decode_residual({}, size, base, {}, 1.f, coding, back, "t"), FormatError);
        // A flipped byte before the coder's last few (its flush, which may not matter) either
        // fails or decodes other codes; none reads past the bytes (the sanitizer builds check
        // that). The container's checksum covers every byte of a payload.
        for (std::size_t i = 0; i + 4 < bytes.size(); ++i) {
            std::vector<unsigned char> flipped = bytes;
            flipped[i] ^= 0x41;
            try {
                decode_residual(flipped, size, base, {}, 1.f, coding, back, "t");
                EXPECT_NE(back, codes) << i;
            } catch (const FormatError&) {
            }
        }
    }
}

TEST(BrickResidual, CodesHoldTheBoundInEveryTypeAtItsEnds) {
    std::mt19937 rng(13);
    struct Case {
        DType type;
        double max_error;
    };
    for (const Case c : {Case{DType::u8, 0}, Case{DType::u8, 1}, Case{DType::u8, 4.7}, Case{DType::i8, 2}, Case{DType::u16, 0},
                         Case{DType::i16, 3}, Case{DType::f32, 1e-3}, Case{DType::f32, 0.25}}) {
        const double lo = dtype_is_float(c.type) ? -1000.0 : dtype_lowest(c.type);
        const double hi = dtype_is_float(c.type) ? 1000.0 : dtype_highest(c.type);
        std::vector<float> original(4000), base(4000), out(4000);
        std::uniform_real_distribution<double> value(lo, hi), noise(-30, 30);
        for (std::size_t i = 0; i < original.size(); ++i) {
            // A quarter at the type's ends, where base + step·code would leave the range.
            double v = i % 4 == 0 ? (i % 8 ? lo : hi) : value(rng);
            original[i] = float(as_sample(v, c.type));
            base[i] = float(as_sample(std::clamp(v + noise(rng), lo, hi), c.type));
        }
        const float step = residual_step(c.max_error, c.type, hi + 2 * c.max_error);
        const std::vector<std::int32_t> codes = residual_codes(original, base, step, c.max_error, c.type);
        // The step leaves room for the float sum: no code needed moving off the nearest one.
        for (std::size_t i = 0; i < codes.size(); ++i)
            ASSERT_EQ(codes[i], std::lround((double(original[i]) - double(base[i])) / double(step))) << dtype_name(c.type) << " " << i;
        apply_residual(base, codes, step, c.type, out.data());
        const double bound = dtype_is_float(c.type) ? c.max_error : std::floor(c.max_error);
        double worst = 0;
        for (std::size_t i = 0; i < out.size(); ++i) {
            worst = std::max(worst, std::abs(double(out[i]) - double(original[i])));
            if (dtype_is_float(c.type)) continue;  // integer types clamp to their range
            ASSERT_GE(out[i], lo) << dtype_name(c.type);
            ASSERT_LE(out[i], hi) << dtype_name(c.type);
        }
        EXPECT_LE(worst, bound) << dtype_name(c.type) << " " << c.max_error;
        // The bound is used, not undershot: some voxel comes close to it.
        EXPECT_GE(worst, 0.9 * bound) << dtype_name(c.type) << " " << c.max_error;
    }
}

TEST(BrickResidual, StepsAndTypesOutsideWhatABoundHoldsAreRefused) {
    EXPECT_EQ(residual_step(0, DType::u8), 1.f);
    EXPECT_EQ(residual_step(2.9, DType::i16), 5.f);
    EXPECT_LT(residual_step(0.5, DType::f32), 1.f);
    for (const DType t : {DType::u32, DType::i32, DType::f64}) EXPECT_THROW(residual_step(1, t), InvalidArgument);
    EXPECT_THROW(residual_step(0, DType::f32), InvalidArgument);
    EXPECT_THROW(residual_step(-1, DType::u8), InvalidArgument);
    EXPECT_THROW(residual_step(std::nan(""), DType::u8), InvalidArgument);
    // A bound below the float spacing of the values, and one that would need codes above 2^30.
    EXPECT_THROW(residual_step(0.01, DType::f32, 1e6), InvalidArgument);
    std::vector<float> original{1e6f}, base{0.f};
    EXPECT_THROW(residual_codes(original, base, residual_step(1e-4, DType::f32), 1e-4, DType::f32), InvalidArgument);
}

// A coded model-1 payload of random codes.
std::vector<unsigned char> random_payload(std::uint32_t edge, std::uint32_t rank, unsigned seed) {
    std::mt19937 rng(seed);
    QuantizedTucker q;
    q.dims = {edge, edge, edge};
    q.ranks = {rank, rank, rank - 1};
    q.allocate();
    for (std::size_t n = 0; n < 3; ++n) {
        for (auto& c : q.factors[n]) c = int(rng() % 201) - 100;
        for (auto& e : q.factor_exponents[n]) e = 24;
    }
    for (auto& c : q.core) c = int(rng() % 41) - 20;
    return encode_coded(q, 0.75f, q.dims);
}

TEST(BrickResidual, TheBaseIsTheTuckerReconstructionOfTheBoxFlooredAndRounded) {
    const std::vector<unsigned char> bytes = random_payload(12, 5, 3);
    const BrickPayload payload = BrickPayload::parse(bytes);
    const Tensor<float> full = reconstruct(payload.model());
    const ResidualBox box{{2, 1, 3}, {8, 10, 7}};
    std::vector<float> base, rounded;
    residual_base(payload, {}, box, {}, DType::f32, base);
    ASSERT_EQ(base.size(), box.voxels());
    std::size_t i = 0;
    double scale = 0;
    for (float v : full.values()) scale = std::max(scale, double(std::abs(v)));
    for (std::size_t z = 0; z < 7; ++z)
        for (std::size_t y = 0; y < 10; ++y)
            for (std::size_t x = 0; x < 8; ++x, ++i) ASSERT_NEAR(base[i], full(x + 2, y + 1, z + 3), 1e-5 * scale);
    // Floored, then rounded for an integer type.
    const BrickFloor floor{true, 0.f, float(0.1 * scale)};
    residual_base(payload, {}, box, floor, DType::i16, rounded);
    for (std::size_t j = 0; j < base.size(); ++j)
        EXPECT_EQ(rounded[j], base[j] < floor.limit() ? 0.f : float(as_sample(base[j], DType::i16))) << j;
}

// Mixed bounds: with finer_lambda the box is coded at E and E - 1, the trade between the two is
// reported whichever is kept, and E - 1 is kept exactly where its saved squared error exceeds
// finer_lambda times its extra bits (never at +inf).
TEST(BrickResidual, AFinerLambdaKeepsTheFinerBoundWhereItsErrorIsWorthItsBits) {
    const std::vector<unsigned char> bytes = random_payload(12, 5, 3);
    const BrickPayload payload = BrickPayload::parse(bytes);
    const ResidualBox box{{1, 1, 1}, {10, 10, 10}};
    std::vector<float> base;
    residual_base(payload, {}, box, {}, DType::i16, base);
    std::mt19937 rng(7);
    std::normal_distribution<double> noise(0, 6);
    std::vector<float> original(base.size());
    for (std::size_t i = 0; i < base.size(); ++i) original[i] = float(std::clamp(std::round(base[i] + noise(rng)), -32768.0, 32767.0));
    const auto squared = [&](const CodedResidual& r) {
        double sum = 0;
        for (std::size_t i = 0; i < original.size(); ++i) sum += (double(r.decoded[i]) - original[i]) * (double(r.decoded[i]) - original[i]);
        return sum;
    };
    const CodedResidual at3 = code_residual(payload, {}, box, {}, DType::i16, 3, original);
    const CodedResidual at2 = code_residual(payload, {}, box, {}, DType::i16, 2, original);
    EXPECT_EQ(at3.bound, 3.0);
    EXPECT_EQ(at3.finer_saved, 0.0);  // no lambda: no trade
    const double saved = squared(at3) - squared(at2), bits = 8.0 * (double(at2.stream.size()) - double(at3.stream.size()));
    ASSERT_GT(saved, 0.0);
    ASSERT_GT(bits, 0.0);
    const double slope = saved / bits;
    // +inf: the trade reported, E kept (a bound everywhere whose trades a target may mix later).
    for (const double lambda : {0.0, slope * 0.9, slope * 1.1, 1e30, double(INFINITY)}) {
        const CodedResidual r = code_residual(payload, {}, box, {}, DType::i16, 3, original, lambda);
        EXPECT_DOUBLE_EQ(r.finer_saved, saved) << lambda;
        EXPECT_DOUBLE_EQ(r.finer_bits, bits) << lambda;
        const CodedResidual& expected = lambda < slope ? at2 : at3;
        EXPECT_EQ(r.bound, expected.bound) << lambda;
        EXPECT_EQ(r.step, expected.step) << lambda;
        EXPECT_EQ(r.stream, expected.stream) << lambda;
        for (std::size_t i = 0; i < original.size(); ++i) ASSERT_LE(std::abs(double(r.decoded[i]) - original[i]), r.bound) << i;
    }
    // A bound of 0 (lossless) or a float type has no finer bound to mix with.
    EXPECT_EQ(code_residual(payload, {}, box, {}, DType::i16, 0, original, 0.0).bound, 0.0);
    EXPECT_EQ(code_residual(payload, {}, box, {}, DType::i16, 0, original, 0.0).finer_bits, 0.0);
    std::vector<float> base32, original32;
    residual_base(payload, {}, box, {}, DType::f32, base32);
    for (const float b : base32) original32.push_back(b + float(noise(rng)));
    const CodedResidual f = code_residual(payload, {}, box, {}, DType::f32, 3, original32, 0.0);
    EXPECT_EQ(f.bound, 3.0);
    EXPECT_EQ(f.finer_bits, 0.0);
    EXPECT_EQ(f.finer_saved, 0.0);
}

TEST(BrickResidual, APayloadCarriesItsSectionAndRefusesABadOne) {
    std::vector<unsigned char> bytes = random_payload(10, 4, 8);
    const std::size_t plain = bytes.size();
    const std::vector<unsigned char> stream{1, 2, 3, 4, 5};
    const ResidualBox box{{2, 2, 2}, {6, 6, 5}};
    {
        // Version 1 (payload flag bit 0, as container version 5 wrote it) is read as such.
        std::vector<unsigned char> v1 = bytes;
        attach_residual(v1, 3.f, box, stream, ResidualCoding::v1);
        EXPECT_EQ(v1[7], 1);
        EXPECT_EQ(BrickPayload::parse(v1).residual().coding, ResidualCoding::v1);
        v1[7] = 3;  // both codings at once
        EXPECT_THROW(BrickPayload::parse(v1), FormatError);
    }
    attach_residual(bytes, 3.f, box, stream);
    {
        const BrickPayload p = BrickPayload::parse(bytes);
        ASSERT_TRUE(p.has_residual());
        EXPECT_EQ(bytes[7], 2);
        EXPECT_EQ(p.residual().coding, ResidualCoding::v2);
        EXPECT_EQ(p.residual().step, 3.f);
        EXPECT_EQ(p.residual().box, box);
        EXPECT_EQ(std::vector<unsigned char>(p.residual().bytes.begin(), p.residual().bytes.end()), stream);
        const auto parts = coded_payload_parts(bytes);
        ASSERT_TRUE(parts);
        EXPECT_EQ(parts->residual_bytes, 20u + stream.size());
        EXPECT_EQ(parts->header_bytes + parts->body_bytes, plain);
    }
    EXPECT_THROW(attach_residual(bytes, 3.f, box, stream), InvalidArgument);  // a second one
    std::vector<unsigned char> other = random_payload(10, 4, 8);
    EXPECT_THROW(attach_residual(other, 3.f, ResidualBox{{5, 0, 0}, {0, 1, 1}}, stream), InvalidArgument);
    EXPECT_THROW(attach_residual(other, std::nanf(""), box, stream), InvalidArgument);
    // Hostile edits of the section: step, box, stream size, a truncated section.
    const auto edited = [&](std::size_t at, const void* value, std::size_t n) {
        std::vector<unsigned char> b = bytes;
        std::memcpy(b.data() + plain + at, value, n);
        return b;
    };
    const float nan = std::nanf(""), negative = -1.f;
    const std::uint16_t wide = 9;
    const std::uint32_t longer = 6;
    // The decoder checks the box against its own cube too.
    {
        std::vector<unsigned char> wide_box = random_payload(10, 4, 8);
        attach_residual(wide_box, 3.f, ResidualBox{{4, 0, 0}, {8, 2, 2}}, stream);
        const BrickPayload p = BrickPayload::parse(wide_box);  // beyond 10, within the default limit
        std::vector<float> cube(1000);
        EXPECT_THROW(apply_brick_residual(p, {}, {}, DType::f32, cube.data(), 10, "t"), FormatError);
    }
    PayloadLimits edge;
    edge.max_edge = 10;
    for (const auto& b : {edited(0, &nan, 4), edited(0, &negative, 4), edited(10, &wide, 2), edited(16, &longer, 4),
                          std::vector<unsigned char>(bytes.begin(), bytes.begin() + plain + 10)})
        EXPECT_THROW(BrickPayload::parse(b, "t", edge), FormatError);
}

}  // namespace
}  // namespace tamr
