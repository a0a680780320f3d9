#include "tamr/core/dtype.hpp"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace tamr
