#include "tamr/tucker/cp_als.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/unfolding.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

template <class T>
CpModel<T> planted_cp(const Shape& dims, std::vector<T> lambda, std::uint64_t seed) {
    CpModel<T> m;
    m.lambda = std::move(lambda);
    for (std::size_t n = 0; n < dims.order(); ++n) {
        Tensor<T> u = test::random_tensor<T>(Shape{dims[n], m.rank()}, seed + n);
        for (std::size_t r = 0; r < m.rank(); ++r) {
            double norm2 = 0;
            for (std::size_t i = 0; i < dims[n]; ++i) norm2 += double(u(i, r)) * double(u(i, r));
            for (std::size_t i = 0; i < dims[n]; ++i) u(i, r) = static_cast<T>(u(i, r) / std::sqrt(norm2));
        }
        m.factors.push_back(std::move(u));
    }
    return m;
}

TEST(CpAls, RecoversAPlantedRankThreeTensorAndItsWeights) {
    for (const Shape& dims : {Shape{12, 10, 9}, Shape{7, 8, 6, 5}}) {
        const CpModel<double> planted = planted_cp<double>(dims, {10.0, 5.0, 2.0}, 3);
        const Tensor<double> a = reconstruct(planted);
        CpOptions options;
        options.tolerance = 1e-12;
        options.max_iterations = 500;
        const CpResult<double> r = cp_als<double>(a.view(), 3, options);
        EXPECT_GT(r.fits.back(), 0.99999) << dims.to_string();
        const Tensor<double> back = reconstruct(r.model);
        EXPECT_LT((distance<double, double>(a.view(), back.view())) / frobenius_norm<double>(a.view()), 1e-5);
        // Sorted descending weights equal the planted ones (the factors are unit norm).
        for (std::size_t k = 0; k < 3; ++k) EXPECT_NEAR(r.model.lambda[k], planted.lambda[k], 1e-3);
    }
}

TEST(CpAls, FitIsTheTrueRelativeResidual) {
    const Tensor<double> a = test::random_tensor<double>(Shape{8, 7, 6}, 5);
    CpOptions options;
    options.max_iterations = 20;
    const CpResult<double> r = cp_als<double>(a.view(), 4, options);
    const Tensor<double> back = reconstruct(r.model);
    const double truth = 1 - distance<double, double>(a.view(), back.view()) / frobenius_norm<double>(a.view());
    EXPECT_NEAR(r.fits.back(), truth, 1e-9);
    for (std::size_t k = 1; k < 4; ++k) EXPECT_GE(r.model.lambda[k - 1], r.model.lambda[k]);
    EXPECT_THROW(cp_als<double>(a.view(), 0), InvalidArgument);
}

TEST(CpAls, MttkrpEqualsTheUnfoldingTimesTheKhatriRaoProduct) {
    const Shape dims{4, 5, 3, 2};
    const Tensor<double> a = test::random_tensor<double>(dims, 1);
    std::vector<Tensor<double>> factors;
    for (std::size_t n = 0; n < 4; ++n) factors.push_back(test::random_tensor<double>(Shape{dims[n], 3}, 10 + n));
    for (std::size_t mode = 0; mode < 4; ++mode) {
        std::vector<Tensor<double>> others;
        for (std::size_t n = 0; n < 4; ++n)
            if (n != mode) others.push_back(factors[n]);
        // The unfolding's columns run over the other modes with the lowest fastest, as KR rows do.
        const Tensor<double> kr = khatri_rao<double>(others);
        const Tensor<double> unfolded = unfold<double>(a.view(), mode);
        Tensor<double> reference(Shape{dims[mode], 3});
        gemm<double>(Op::none, Op::none, 1.0, unfolded.view(), kr.view(), 0.0, reference.view());
        const Tensor<double> fast = mttkrp<double>(a.view(), factors, mode);
        EXPECT_LT(test::max_abs_difference<double>(fast.view(), reference.view()), 1e-12) << "mode " << mode;
    }
}

}  // namespace
}  // namespace tamr
