#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

TEST(Truncation, TruncatedModelIsTheLeadingBlockOfCoreAndFactors) {
    const Tensor<double> a = test::planted_tensor<double>(Shape{11, 10, 9}, {6, 5, 4}, 1);
    const TuckerModel<double> m = hosvd<double>(a.view(), std::vector<std::size_t>{6, 5, 4});
    const std::vector<std::size_t> k{3, 2, 4};
    const TuckerModel<double> t = m.truncated(k);
    EXPECT_EQ(t.ranks(), (Shape{3, 2, 4}));
    for (std::size_t n = 0; n < 3; ++n)
        for (std::size_t r = 0; r < k[n]; ++r)
            for (std::size_t i = 0; i < a.dim(n); ++i) EXPECT_EQ(t.factors[n](i, r), m.factors[n](i, r));
    for (std::size_t z = 0; z < 4; ++z)
        for (std::size_t y = 0; y < 2; ++y)
            for (std::size_t x = 0; x < 3; ++x) EXPECT_EQ(t.core(x, y, z), m.core(x, y, z));
    EXPECT_THROW(m.truncated(std::vector<std::size_t>{7, 1, 1}), InvalidArgument);
    EXPECT_THROW(m.truncated(std::vector<std::size_t>{0, 1, 1}), InvalidArgument);
}

TEST(Truncation, TruncatedHosvdEqualsTheDirectLowerRankHosvd) {
    // Sec. 3.5: the HOSVD core is all-orthogonal and ordered, so rank-K of rank-R is rank-K.
    Tensor<double> a = test::planted_tensor<double>(Shape{14, 12, 10}, {8, 8, 8}, 2);
    const std::vector<std::size_t> big{8, 8, 8};
    const TuckerModel<double> m = hosvd<double>(a.view(), big);
    for (std::size_t k : {2u, 4u, 6u}) {
        const std::vector<std::size_t> kk(3, k);
        const Tensor<double> truncated = reconstruct(m.truncated(kk));
        const Tensor<double> direct = reconstruct(hosvd<double>(a.view(), kk));
        EXPECT_LT(test::max_abs_difference<double>(truncated.view(), direct.view()), 1e-9) << "K = " << k;
    }
}

TEST(Truncation, ErrorGrowsAsTheRankShrinks) {
    Tensor<float> a = Tensor<float>::from(test::planted_tensor<double>(Shape{20, 20, 20}, {10, 10, 10}, 3).view());
    const HooiResult<float> r = hooi<float>(a.view(), std::vector<std::size_t>{10, 10, 10});
    double previous = -1;
    for (std::size_t k : {10u, 8u, 6u, 4u, 2u}) {
        const Tensor<float> back = reconstruct(r.model.truncated(std::vector<std::size_t>(3, k)));
        const double error = distance<float, float>(a.view(), back.view());
        EXPECT_GT(error, previous) << "K = " << k;
        previous = error;
    }
}

}  // namespace
}  // namespace tamr
