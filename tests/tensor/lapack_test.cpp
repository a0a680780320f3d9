#include "tamr/tensor/lapack.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {
namespace {

template <class T>
class LapackTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(LapackTest, Scalars);

template <class T>
Tensor<T> product(Op op_a, const Tensor<T>& a, Op op_b, const Tensor<T>& b) {
    const std::size_t m = op_a == Op::none ? a.dim(0) : a.dim(1);
    const std::size_t n = op_b == Op::none ? b.dim(1) : b.dim(0);
    Tensor<T> c(Shape{m, n});
    gemm<T>(op_a, op_b, T(1), a.view(), b.view(), T(0), c.view());
    return c;
}

TYPED_TEST(LapackTest, TopEigenpairsSatisfyAvEqualsLambdaVInDescendingOrder) {
    using T = TypeParam;
    const Tensor<T> x = test::random_tensor<T>(Shape{9, 20}, 4);
    const Tensor<T> a = product(Op::none, x, Op::transpose, x);  // symmetric positive
    // 4 of 9 takes the all-pairs path (syevd), 1 of 9 the subset path (syevr).
    const EigenPairs<T> one = symmetric_eigen_top<T>(a.view(), 1);
    const EigenPairs<T> e = symmetric_eigen_top<T>(a.view(), 4);
    ASSERT_EQ(e.values.size(), 4u);
    EXPECT_NEAR(one.values[0], e.values[0], test::tolerance<T>(1e-9, 1e-2));
    double dot = 0;
    for (std::size_t i = 0; i < 9; ++i) dot += double(one.vectors(i, 0)) * double(e.vectors(i, 0));
    EXPECT_NEAR(std::abs(dot), 1.0, test::tolerance<T>(1e-9, 1e-4));
    for (std::size_t j = 1; j < 4; ++j) EXPECT_GE(e.values[j - 1], e.values[j]);
    const Tensor<T> av = product(Op::none, a, Op::none, e.vectors);
    for (std::size_t j = 0; j < 4; ++j)
        for (std::size_t i = 0; i < 9; ++i)
            EXPECT_NEAR(av(i, j), e.values[j] * e.vectors(i, j), test::tolerance<T>(1e-9, 1e-2));
    EXPECT_LT(test::orthonormality_error(e.vectors), test::tolerance<T>(1e-12, 1e-5));
    // The largest eigenvalue of all 9 is the first of the top 4.
    const EigenPairs<T> all = symmetric_eigen_top<T>(a.view(), 9);
    EXPECT_NEAR(all.values[0], e.values[0], test::tolerance<T>(1e-9, 1e-2));
    EXPECT_THROW(symmetric_eigen_top<T>(a.view(), 10), InvalidArgument);
}

TYPED_TEST(LapackTest, LeadingSingularVectorsForWideAndTallMatrices) {
    using T = TypeParam;
    for (auto shape : {Shape{5, 12}, Shape{12, 5}}) {
        const Tensor<T> a = test::random_tensor<T>(shape, 8);
        const SingularVectors<T> s = svd_left<T>(a.view(), 3);
        EXPECT_LT(test::orthonormality_error(s.left), test::tolerance<T>(1e-12, 1e-5));
        // ||A^T u_j|| = sigma_j and the sigma are the square roots of the eigenvalues of A A^T.
        const Tensor<T> atu = product(Op::transpose, a, Op::none, s.left);
        const EigenPairs<T> e = symmetric_eigen_top<T>(product(Op::none, a, Op::transpose, a).view(), 3);
        for (std::size_t j = 0; j < 3; ++j) {
            double norm2 = 0;
            for (std::size_t i = 0; i < atu.dim(0); ++i) norm2 += double(atu(i, j)) * double(atu(i, j));
            EXPECT_NEAR(std::sqrt(norm2), s.values[j], test::tolerance<T>(1e-10, 1e-4));
            EXPECT_NEAR(s.values[j] * s.values[j], e.values[j], test::tolerance<T>(1e-9, 1e-2));
        }
    }
}

TYPED_TEST(LapackTest, ThinSvdReconstructsTheMatrix) {
    using T = TypeParam;
    const Tensor<T> a = test::random_tensor<T>(Shape{7, 4}, 5);
    Svd<T> d = svd<T>(a.view());
    for (std::size_t r = 0; r < 4; ++r)
        for (std::size_t i = 0; i < 7; ++i) d.u(i, r) *= d.s[r];
    const Tensor<T> back = product(Op::none, d.u, Op::none, d.vt);
    EXPECT_LT(test::max_abs_difference<T>(a.view(), back.view()), test::tolerance<T>(1e-12, 1e-5));
}

TYPED_TEST(LapackTest, PseudoInverseMeetsThePenroseConditionsAlsoWhenRankDeficient) {
    using T = TypeParam;
    const Tensor<T> x = test::random_tensor<T>(Shape{6, 2}, 6), y = test::random_tensor<T>(Shape{2, 4}, 7);
    for (const Tensor<T>& a : {test::random_tensor<T>(Shape{6, 4}, 3), product(Op::none, x, Op::none, y)}) {
        const Tensor<T> p = pseudo_inverse<T>(a.view());
        ASSERT_EQ(p.shape(), (Shape{4, 6}));
        const Tensor<T> apa = product(Op::none, product(Op::none, a, Op::none, p), Op::none, a);
        const Tensor<T> pap = product(Op::none, product(Op::none, p, Op::none, a), Op::none, p);
        EXPECT_LT(test::max_abs_difference<T>(apa.view(), a.view()), test::tolerance<T>(1e-10, 1e-3));
        EXPECT_LT(test::max_abs_difference<T>(pap.view(), p.view()), test::tolerance<T>(1e-10, 1e-3));
    }
}

TYPED_TEST(LapackTest, RandomOrthonormalIsOrthonormalAndDeterministic) {
    using T = TypeParam;
    const Tensor<T> q = random_orthonormal<T>(17, 6, 42);
    EXPECT_LT(test::orthonormality_error(q), test::tolerance<T>(1e-12, 1e-5));
    const Tensor<T> again = random_orthonormal<T>(17, 6, 42);
    EXPECT_EQ(test::max_abs_difference<T>(q.view(), again.view()), 0.0);
    const Tensor<T> other = random_orthonormal<T>(17, 6, 43);
    EXPECT_GT(test::max_abs_difference<T>(q.view(), other.view()), 0.01);
    EXPECT_THROW(random_orthonormal<T>(3, 4, 1), InvalidArgument);
}

}  // namespace
}  // namespace tamr
