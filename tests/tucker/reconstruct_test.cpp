#include "tamr/tucker/reconstruct.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"

namespace tamr {
namespace {

template <class T>
class ReconstructTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ReconstructTest, Scalars);

TYPED_TEST(ReconstructTest, TtmChainElementwiseAndProgressiveAgree) {
    using T = TypeParam;
    for (const Shape& dims : {Shape{7, 5, 6}, Shape{4, 5, 3, 6}}) {
        TuckerModel<T> m;
        std::vector<std::size_t> ranks;
        for (std::size_t n = 0; n < dims.order(); ++n) ranks.push_back(std::min<std::size_t>(3, dims[n]) - (n % 2));
        m.core = test::random_tensor<T>(Shape(ranks), 1);
        for (std::size_t n = 0; n < dims.order(); ++n) m.factors.push_back(test::random_tensor<T>(Shape{dims[n], ranks[n]}, 2 + n));
        const Tensor<T> chain = reconstruct(m);
        const Tensor<T> elementwise = reconstruct_elementwise(m);
        const Tensor<T> progressive = reconstruct_progressive(m);
        ASSERT_EQ(chain.shape(), dims);
        EXPECT_LT(test::max_abs_difference<T>(chain.view(), elementwise.view()), test::tolerance<T>(1e-12, 1e-4));
        EXPECT_LT(test::max_abs_difference<T>(chain.view(), progressive.view()), test::tolerance<T>(1e-12, 1e-4));
        // One element directly from Eq. 3.21 by explicit sums.
        std::vector<std::size_t> index(dims.order());
        for (std::size_t n = 0; n < dims.order(); ++n) index[n] = dims[n] - 1 - n % dims[n];
        double expected = 0;
        std::vector<std::size_t> r(dims.order(), 0);
        for (std::size_t c = 0; c < m.core.numel(); ++c) {
            std::size_t rest = c;
            double term = double(m.core.data()[c]);
            for (std::size_t n = 0; n < dims.order(); ++n) {
                term *= double(m.factors[n](index[n], rest % ranks[n]));
                rest /= ranks[n];
            }
            expected += term;
        }
        EXPECT_NEAR(reconstruct_element(m, index), expected, test::tolerance<T>(1e-12, 1e-4));
    }
}

TYPED_TEST(ReconstructTest, OutOfRangeElementIsRejected) {
    using T = TypeParam;
    TuckerModel<T> m;
    m.core = Tensor<T>{2, 2, 2};
    for (int n = 0; n < 3; ++n) m.factors.push_back(Tensor<T>{4, 2});
    const std::size_t bad[] = {4, 0, 0};
    EXPECT_THROW(reconstruct_element(m, bad), InvalidArgument);
    m.factors[1] = Tensor<T>{4, 3};
    EXPECT_THROW(reconstruct(m), InvalidArgument);
}

}  // namespace
}  // namespace tamr
