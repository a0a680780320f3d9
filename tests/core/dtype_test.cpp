#include "tamr/core/dtype.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(DType, NamesRoundTripAndSizesMatchTheCTypes) {
    const std::pair<DType, std::size_t> cases[] = {
        {DType::u8, 1}, {DType::i8, 1}, {DType::u16, 2}, {DType::i16, 2},
        {DType::u32, 4}, {DType::i32, 4}, {DType::f32, 4}, {DType::f64, 8}};
    for (auto [type, size] : cases) {
        EXPECT_EQ(parse_dtype(dtype_name(type)), type);
        EXPECT_EQ(dtype_size(type), size);
    }
    EXPECT_EQ(parse_dtype("uint16"), DType::u16);
    EXPECT_EQ(parse_dtype("float"), DType::f32);
    EXPECT_TRUE(dtype_is_float(DType::f64));
    EXPECT_FALSE(dtype_is_float(DType::i32));
    EXPECT_EQ(dtype_lowest(DType::i16), -32768.0);
    EXPECT_EQ(dtype_highest(DType::u8), 255.0);
}

TEST(DType, UnknownNameIsRejectedWithTheAcceptedSpellings) {
    try {
        parse_dtype("u12");
        FAIL() << "expected InvalidArgument";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("u12"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("f32"), std::string::npos);
    }
}

TEST(DType, AsSampleRoundsAndClampsIntegersAndKeepsFloats) {
    EXPECT_EQ(as_sample(2.5, DType::u8), 2.0);  // nearest, ties to even, as the writers
    EXPECT_EQ(as_sample(2.6, DType::u8), 3.0);
    EXPECT_EQ(as_sample(-4.0, DType::u8), 0.0);
    EXPECT_EQ(as_sample(300.0, DType::u8), 255.0);
    EXPECT_EQ(as_sample(-40000.0, DType::i16), -32768.0);
    EXPECT_EQ(as_sample(2.6, DType::f32), 2.6);
}

// as_sample rounds without std::nearbyint's call: the same doubles, bit for bit (the sign of a
// zero included), for ties, both signs, every integer type, values near and past 2^52, the
// infinities and NaN.
TEST(DType, AsSampleIsNearbyintAndClampBitForBit) {
    std::vector<double> values = {0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.3, 127.5, 128.5,
                                  255.5, 256.0, -128.5, 32767.5, -32768.5, 65535.5, 4294967295.5, 2147483647.5,
                                  -2147483648.5, 0x1p52 - 0.5, 0x1p52, 0x1p52 + 1, -0x1p52 + 0.5, 0x1p53 + 2, 1e300, -1e300,
                                  INFINITY, -INFINITY};
    for (int i = -2000; i <= 2000; ++i) values.push_back(i * 0.25 + i * 1e-7), values.push_back(i * 37.5);
    for (const DType type : {DType::u8, DType::i8, DType::u16, DType::i16, DType::u32, DType::i32}) {
        for (const double v : values) {
            const double expected = std::clamp(std::nearbyint(v), dtype_lowest(type), dtype_highest(type)), got = as_sample(v, type);
            EXPECT_EQ(std::signbit(got), std::signbit(expected)) << v;
            EXPECT_EQ(got, expected) << v << " as " << dtype_name(type);
        }
        EXPECT_TRUE(std::isnan(as_sample(NAN, type)));
    }
}

}  // namespace
}  // namespace tamr
