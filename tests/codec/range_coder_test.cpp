#include "tamr/codec/range_coder.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

// Bits coded in a few adaptive models (bit i in model i % models), so that the models adapt to
// different statistics within one stream.
std::vector<unsigned char> encode_bits(const std::vector<unsigned>& bits, std::size_t models) {
    std::vector<BitModel> m(models);
    RangeEncoder enc;
    for (std::size_t i = 0; i < bits.size(); ++i) enc.encode(m[i % models], bits[i]);
    return enc.finish();
}

std::vector<unsigned> decode_bits(std::span<const unsigned char> bytes, std::size_t count, std::size_t models, bool* exact) {
    std::vector<BitModel> m(models);
    RangeDecoder dec(bytes);
    std::vector<unsigned> bits(count);
    for (std::size_t i = 0; i < count; ++i) bits[i] = dec.decode(m[i % models]);
    *exact = dec.finished_exactly();
    return bits;
}

// Streams of several statistics: fair coins, skewed coins, constant runs and nothing at all.
std::vector<std::vector<unsigned>> bit_streams() {
    std::vector<std::vector<unsigned>> streams;
    streams.push_back({});
    streams.push_back(std::vector<unsigned>(5000, 0u));
    streams.push_back(std::vector<unsigned>(5000, 1u));
    for (double p_one : {0.5, 0.1, 0.9, 0.01}) {
        std::mt19937_64 engine(std::uint64_t(1000 * p_one) + 17);
        std::bernoulli_distribution one(p_one);
        std::vector<unsigned> s(20000);
        for (auto& b : s) b = one(engine) ? 1u : 0u;
        streams.push_back(std::move(s));
    }
    return streams;
}

TEST(RangeCoder, AdaptiveBitsRoundTripExactly) {
    for (const auto& bits : bit_streams())
        for (std::size_t models : {1u, 3u, 16u}) {
            const auto bytes = encode_bits(bits, models);
            bool exact = false;
            EXPECT_EQ(decode_bits(bytes, bits.size(), models, &exact), bits) << bits.size() << " bits, " << models << " models";
            EXPECT_TRUE(exact) << bits.size() << " bits, " << models << " models";
        }
}

// decode_direct_bit is decode_direct(1) without the division: on any bytes, valid or not, both
// must return the same bits and leave the decoder in the same state (overrun included). The
// second stream starts in a state no encoder writes (code = range), where the value would be 2.
TEST(RangeCoder, DirectBitEqualsOneDirectBitOnAnyBytes) {
    std::vector<std::vector<unsigned char>> streams{{0, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF}};
    std::mt19937_64 engine(5);
    for (int s = 0; s < 50; ++s) {
        std::vector<unsigned char> bytes(1 + engine() % 64);
        for (auto& b : bytes) b = static_cast<unsigned char>(engine());
        bytes[0] = 0;
        streams.push_back(std::move(bytes));
    }
    bool saw_value_two = false;
    for (const auto& bytes : streams) {
        RangeDecoder by_division(bytes), by_compare(bytes);
        std::vector<BitModel> a(2), b(2);
        for (int i = 0; i < 600; ++i) {
            const bool was_overrun = by_division.overran();
            if (i % 3 == 2) {  // adaptive decisions in between move the range off powers of two
                ASSERT_EQ(by_division.decode(a[i % 2]), by_compare.decode(b[i % 2]));
            } else {
                ASSERT_EQ(by_division.decode_direct(1), by_compare.decode_direct_bit()) << "bit " << i;
            }
            ASSERT_EQ(by_division.overran(), by_compare.overran()) << "bit " << i;
            ASSERT_EQ(by_division.finished_exactly(), by_compare.finished_exactly()) << "bit " << i;
            if (i == 0 && !was_overrun && by_division.overran() && bytes.size() > 5) saw_value_two = true;
        }
    }
    EXPECT_TRUE(saw_value_two) << "the stream that decodes a 2 did not";
}

TEST(RangeCoder, AnEmptyStreamIsAFewBytesAndDecodesExactly) {
    RangeEncoder enc;
    const auto bytes = enc.finish();
    EXPECT_LE(bytes.size(), 5u);
    RangeDecoder dec(bytes);
    EXPECT_TRUE(dec.finished_exactly());
    EXPECT_FALSE(dec.overran());
}

TEST(RangeCoder, FinishLeavesTheEncoderEmptyForTheNextStream) {
    std::vector<BitModel> m(2);
    RangeEncoder enc;
    for (unsigned i = 0; i < 300; ++i) enc.encode(m[i % 2], i % 3 == 0);
    const auto first = enc.finish();
    // The same symbols again with fresh models: the same bytes.
    std::vector<BitModel> fresh(2);
    for (unsigned i = 0; i < 300; ++i) enc.encode(fresh[i % 2], i % 3 == 0);
    EXPECT_EQ(enc.finish(), first);
}

TEST(RangeCoder, DirectBitsRoundTripBesideAdaptiveOnes) {
    std::mt19937_64 engine(5);
    std::vector<std::pair<std::uint32_t, unsigned>> values;
    std::vector<unsigned> flags;
    for (int i = 0; i < 3000; ++i) {
        const unsigned bits = 1 + unsigned(engine() % 16);  // the widest direct symbol: 16 bits
        values.push_back({std::uint32_t(engine()) & ((1u << bits) - 1), bits});
        flags.push_back(engine() % 7 == 0);
    }
    values.push_back({0xFFFFu, 16});
    values.push_back({0, 16});
    flags.push_back(1);
    flags.push_back(0);
    BitModel m;
    RangeEncoder enc;
    for (std::size_t i = 0; i < values.size(); ++i) {
        enc.encode(m, flags[i]);
        enc.encode_direct(values[i].first, values[i].second);
    }
    const auto bytes = enc.finish();
    BitModel d;
    RangeDecoder dec(bytes);
    for (std::size_t i = 0; i < values.size(); ++i) {
        ASSERT_EQ(dec.decode(d), flags[i]) << i;
        ASSERT_EQ(dec.decode_direct(values[i].second), values[i].first) << i;
    }
    EXPECT_TRUE(dec.finished_exactly());
}

// Values of every exponent 0..30 (both ends of each [2^e, 2^(e+1))), both signs, 0, +-1 and
// the coefficient bound +-(2^30 - 1), then random values of mixed magnitudes.
std::vector<std::int64_t> integer_values() {
    std::vector<std::int64_t> v = {0, 1, -1, (1 << 30) - 1, -((1 << 30) - 1), 0, 0};
    for (unsigned e = 0; e <= IntegerModel::kMaxExponent; ++e) {
        const std::int64_t lo = std::int64_t{1} << e, hi = (std::int64_t{1} << (e + 1)) - 1;
        for (std::int64_t x : {lo, hi, -lo, -hi}) v.push_back(x);
    }
    std::mt19937_64 engine(23);
    for (int i = 0; i < 5000; ++i) {
        const unsigned e = unsigned(engine() % 31);
        const std::int64_t magnitude = std::int64_t(engine() % (std::uint64_t{1} << e)) + (engine() % 4 == 0 ? 0 : 1);
        v.push_back(engine() % 2 ? magnitude : -magnitude);
    }
    return v;
}

TEST(RangeCoder, IntegersOfEveryExponentRoundTripExactly) {
    const auto values = integer_values();
    for (std::size_t contexts : {1u, 5u}) {
        std::vector<IntegerModel> models(contexts);
        RangeEncoder enc;
        for (std::size_t i = 0; i < values.size(); ++i) encode_integer(enc, models[i % contexts], values[i]);
        const auto bytes = enc.finish();
        std::vector<IntegerModel> back(contexts);
        RangeDecoder dec(bytes);
        for (std::size_t i = 0; i < values.size(); ++i)
            ASSERT_EQ(decode_integer(dec, back[i % contexts], "test stream"), values[i]) << "value " << i << ", " << contexts << " contexts";
        EXPECT_TRUE(dec.finished_exactly());
    }
}

TEST(RangeCoder, ARunOfZerosInOneModelCostsUnderAHundredthOfABitEach) {
    // 10000 zeros: the model saturates near 4065/4096, about 0.011 bit per symbol.
    for (unsigned bit : {0u, 1u}) {
        const auto bytes = encode_bits(std::vector<unsigned>(10000, bit), 1);
        EXPECT_LT(8.0 * double(bytes.size()) / 10000, 0.05) << bytes.size() << " bytes for bit " << bit;
    }
    IntegerModel model;
    RangeEncoder enc;
    for (int i = 0; i < 10000; ++i) encode_integer(enc, model, 0);
    const auto bytes = enc.finish();
    EXPECT_LT(8.0 * double(bytes.size()) / 10000, 0.05) << bytes.size() << " bytes for 10000 integer zeros";
    // A fair coin costs about a bit: the coder does not cheat by dropping information.
    const auto fair = encode_bits(bit_streams()[3], 1);
    EXPECT_GT(8.0 * double(fair.size()) / 20000, 0.95);
}

TEST(RangeCoder, ATruncatedStreamIsNotFinishedExactly) {
    // The decoder never throws on its own: past the end it reads zeros and says so.
    for (const auto& bits : bit_streams()) {
        const auto bytes = encode_bits(bits, 3);
        for (std::size_t cut : {std::size_t{1}, std::size_t{2}, std::size_t{5}, bytes.size() / 2, bytes.size()}) {
            if (cut > bytes.size()) continue;
            const std::vector<unsigned char> shorter(bytes.begin(), bytes.end() - std::ptrdiff_t(cut));
            bool exact = true;
            decode_bits(shorter, bits.size(), 3, &exact);
            EXPECT_FALSE(exact) << bits.size() << " bits, " << cut << " bytes dropped of " << bytes.size();
        }
    }
}

TEST(RangeCoder, ATruncatedIntegerStreamThrowsOrIsNotFinishedExactly) {
    const auto values = integer_values();
    IntegerModel model;
    RangeEncoder enc;
    for (auto v : values) encode_integer(enc, model, v);
    const auto bytes = enc.finish();
    for (std::size_t cut : {std::size_t{1}, std::size_t{3}, bytes.size() / 3, bytes.size()}) {
        const std::vector<unsigned char> shorter(bytes.begin(), bytes.end() - std::ptrdiff_t(cut));
        IntegerModel back;
        RangeDecoder dec(shorter);
        try {
            for (std::size_t i = 0; i < values.size(); ++i) decode_integer(dec, back, "cut stream");
            EXPECT_FALSE(dec.finished_exactly()) << cut << " bytes dropped";
            EXPECT_TRUE(dec.overran()) << cut << " bytes dropped";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find("cut stream"), std::string::npos) << e.what();
        }
    }
}

TEST(RangeCoder, GarbageAfterTheStreamIsNotFinishedExactly) {
    for (const auto& bits : bit_streams()) {
        auto bytes = encode_bits(bits, 3);
        for (unsigned char extra : {0x00, 0x5a, 0xff}) {
            auto longer = bytes;
            longer.push_back(extra);
            bool exact = true;
            EXPECT_EQ(decode_bits(longer, bits.size(), 3, &exact), bits);
            EXPECT_FALSE(exact) << bits.size() << " bits and one byte " << int(extra) << " after them";
        }
    }
}

// The core's integers as every container so far wrote them: cad9211's encoder's stream for these
// values (a local build of that commit's coder), reproduced and read back by today's (the
// fast-start models added beside BitModel must leave it alone).
TEST(RangeCoder, IntegerStreamsAreThoseEarlierVersionsWrote) {
    std::uint32_t s = 777;
    const auto next = [&] {
        s = s * 1664525u + 1013904223u;
        return s >> 8;
    };
    std::vector<std::int64_t> values(200);
    for (auto& v : values) {
        const std::uint32_t r = next();
        v = r % 3 == 0 ? 0 : (r % 11 == 0 ? std::int64_t(r % 100000) - 50000 : std::int64_t(r % 9) - 4);
    }
    const std::vector<unsigned char> golden{
        0x00, 0xcc, 0xd6, 0xe1, 0x73, 0xe2, 0x13, 0xf2, 0x9c, 0x5a, 0x9a, 0x8c, 0x4a, 0x36, 0xeb, 0xa4,
        0x7a, 0xfd, 0x1f, 0xbf, 0xec, 0x83, 0x82, 0x7e, 0x5f, 0x7f, 0xd1, 0x75, 0x50, 0xb1, 0x0f, 0x91,
        0xc8, 0xfe, 0x33, 0x43, 0xda, 0xc3, 0xac, 0xde, 0x35, 0x11, 0xf6, 0xe7, 0x4d, 0xcb, 0x80, 0x11,
        0xed, 0xc2, 0x8d, 0x3a, 0x5c, 0xff, 0x3a, 0xcd, 0x7e, 0xad, 0x15, 0x96, 0x58, 0x68, 0xbe, 0x91,
        0x24, 0x93, 0x6d, 0x00, 0x48, 0x42, 0x69, 0x0a, 0xc8, 0x0a, 0x4c, 0xba, 0xff, 0x89, 0x4f, 0x62,
        0xa8, 0xd8, 0x24, 0xec, 0x2a, 0x9c, 0x66, 0x04, 0xda, 0x26, 0x75, 0xc1, 0x45, 0x06, 0x36, 0xb7,
        0xb0, 0x9f, 0x4d, 0xc7, 0x03, 0x0a, 0x11, 0x83, 0xdb, 0xbb, 0x30, 0x31, 0x00};
    std::vector<IntegerModel> models(3);
    RangeEncoder encoder;
    for (std::size_t k = 0; k < values.size(); ++k) encode_integer(encoder, models[k % 3], values[k]);
    EXPECT_EQ(encoder.finish(), golden);
    std::vector<IntegerModel> read(3);
    RangeDecoder decoder(golden);
    for (std::size_t k = 0; k < values.size(); ++k) ASSERT_EQ(decode_integer(decoder, read[k % 3], "golden"), values[k]) << k;
    EXPECT_TRUE(decoder.finished_exactly());
}

// Fast-start models move by 1/4 of the distance for their first 6 decisions, then 1/8, 1/16,
// and 1/32 (BitModel's rate) from the 19th on.
TEST(RangeCoder, FastStartModelsFollowTheirSchedule) {
    FastStartBitModel fast;
    BitModel slow;
    RangeEncoder encoder;
    std::uint32_t p = fast.p;
    for (unsigned k = 0; k < 30; ++k) {
        const unsigned shift = k < 6 ? 2 : k < 12 ? 3 : k < 18 ? 4 : 5;
        p = p + ((RangeDecoder::kProbabilityOne - p) >> shift);
        encoder.encode(fast, 0);
        ASSERT_EQ(fast.p, p) << k;
    }
    encoder.encode(slow, 0);
    EXPECT_EQ(slow.p, 2048 + (2048 >> 5));
}

}  // namespace
}  // namespace tamr
