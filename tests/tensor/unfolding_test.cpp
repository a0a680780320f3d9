#include "tamr/tensor/unfolding.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {
namespace {

template <class T>
class UnfoldingTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(UnfoldingTest, Scalars);

TYPED_TEST(UnfoldingTest, ColumnsRunOverTheOtherIndicesInColumnMajorOrder) {
    using T = TypeParam;
    const Tensor<T> a = test::random_tensor<T>(Shape{3, 4, 5}, 1);
    const Tensor<T> a1 = unfold<T>(a.view(), 1);
    ASSERT_EQ(a1.shape(), (Shape{4, 15}));
    for (std::size_t i = 0; i < 3; ++i)
        for (std::size_t j = 0; j < 4; ++j)
            for (std::size_t k = 0; k < 5; ++k) EXPECT_EQ(a1(j, i + 3 * k), a(i, j, k));
    const Tensor<T> a2 = unfold<T>(a.view(), 2);
    EXPECT_EQ(a2(4, 2 + 3 * 3), a(2, 3, 4));
}

TYPED_TEST(UnfoldingTest, GramEqualsTheUnfoldingTimesItsTransposeForEveryMode) {
    using T = TypeParam;
    // Mode 0 of the second shape sums over 5000 columns: more than one float block.
    for (const Shape& shape : {Shape{4, 6, 9, 3}, Shape{7, 100, 50}, Shape{9, 11, 8}}) {
        const Tensor<T> a = test::random_tensor<T>(shape, 2);
        for (std::size_t mode = 0; mode < shape.order(); ++mode) {
            const Tensor<double> g = gram<T>(a.view(), mode);
            const Tensor<double> unfolded = Tensor<double>::from(unfold<T>(a.view(), mode).view());
            Tensor<double> reference(Shape{shape[mode], shape[mode]});
            gemm<double>(Op::none, Op::transpose, 1.0, unfolded.view(), unfolded.view(), 0.0, reference.view());
            const double scale = static_cast<double>(shape.numel() / shape[mode]);
            EXPECT_LT(test::max_abs_difference<double>(g.view(), reference.view()) / scale, test::tolerance<T>(1e-13, 1e-6))
                << shape.to_string() << " mode " << mode;
        }
    }
}

}  // namespace
}  // namespace tamr
