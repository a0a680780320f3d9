#include "tamr/volume/array_source.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <limits>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(ArraySource, ReadsEveryTypeInPlaceThroughAnyStrides) {
    const Dims3 d{5, 4, 3};
    std::vector<std::int16_t> x_fastest(60), z_fastest(60);
    for (std::size_t z = 0; z < 3; ++z)
        for (std::size_t y = 0; y < 4; ++y)
            for (std::size_t x = 0; x < 5; ++x) {
                const auto value = static_cast<std::int16_t>(100 * z + 10 * y + x - 200);
                x_fastest[x + 5 * (y + 4 * z)] = value;
                z_fastest[z + 3 * (y + 4 * x)] = value;  // a Fortran-order (z, y, x) numpy array
            }
    const auto a = make_array_source(ArrayView::contiguous(x_fastest.data(), DType::i16, d));
    ArrayView fortran;
    fortran.data = z_fastest.data();
    fortran.dtype = DType::i16;
    fortran.dims = d;
    fortran.strides = {12, 3, 1};
    const auto b = make_array_source(fortran);
    EXPECT_EQ(a->info().dtype, DType::i16);
    const Tensor<float> ta = a->read_all(), tb = b->read_all();
    for (std::size_t i = 0; i < 60; ++i) {
        EXPECT_EQ(ta.data()[i], float(x_fastest[i]));
        EXPECT_EQ(tb.data()[i], ta.data()[i]);
    }
    std::vector<float> box(2 * 2 * 2);
    b->read_box(Box{{3, 2, 1}, {5, 4, 3}}, box);
    EXPECT_EQ(box[0], ta(3, 2, 1));
    EXPECT_EQ(box[7], ta(4, 3, 2));
    EXPECT_EQ(a->value_range().min, -200);
    EXPECT_EQ(a->value_range().max, 34);  // 100 * 2 + 10 * 3 + 4 - 200
}

TEST(ArraySource, OverlappingStridesNullDataAndZeroDimsAreRefused) {
    std::vector<float> data(64);
    ArrayView v = ArrayView::contiguous(data.data(), DType::f32, {4, 4, 4});
    v.strides = {1, 2, 16};  // rows overlap
    EXPECT_THROW(make_array_source(v), InvalidArgument);
    EXPECT_THROW(make_array_source(ArrayView::contiguous(nullptr, DType::f32, {4, 4, 4})), InvalidArgument);
    EXPECT_THROW(make_array_source(ArrayView::contiguous(data.data(), DType::f32, {4, 0, 4})), InvalidArgument);
}

TEST(ArraySource, NonFiniteValuesFollowThePolicy) {
    std::vector<float> data(8, 1.f);
    data[5] = std::numeric_limits<float>::quiet_NaN();
    const auto s = make_array_source(ArrayView::contiguous(data.data(), DType::f32, {2, 2, 2}));
    EXPECT_THROW(s->read_all(), FormatError);
    s->set_nonfinite(NonFinite::zero);
    EXPECT_EQ(s->read_all().data()[5], 0.f);
}

}  // namespace
}  // namespace tamr
