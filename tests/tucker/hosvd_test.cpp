#include "tamr/tucker/hosvd.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

template <class T>
class HosvdTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(HosvdTest, Scalars);

struct Case {
    Shape dims;
    std::vector<std::size_t> ranks;
};
const Case kCases[] = {{Shape{9, 7, 11}, {3, 4, 2}}, {Shape{13, 5, 6, 7}, {2, 3, 3, 4}}, {Shape{17, 17, 15}, {5, 5, 5}}};

template <class T>
double relative_error(const Tensor<T>& a, const TuckerModel<T>& m) {
    const Tensor<T> back = reconstruct(m);
    return distance<T, T>(a.view(), back.view()) / frobenius_norm<T>(a.view());
}

TYPED_TEST(HosvdTest, EveryMethodRecoversATensorOfKnownMultilinearRankExactly) {
    using T = TypeParam;
    const double tol = test::tolerance<T>(1e-10, 2e-5);
    for (const Case& c : kCases) {
        const Tensor<T> a = test::planted_tensor<T>(c.dims, c.ranks, 5);
        const TuckerModel<T> models[] = {
            hosvd<T>(a.view(), c.ranks, ModeSolver::svd), hosvd<T>(a.view(), c.ranks, ModeSolver::eig),
            st_hosvd<T>(a.view(), c.ranks, ModeSolver::eig), st_hosvd<T>(a.view(), c.ranks, ModeSolver::svd),
            hooi<T>(a.view(), c.ranks).model};
        for (const auto& m : models) {
            EXPECT_EQ(m.ranks(), Shape(c.ranks));
            EXPECT_LT(relative_error(a, m), tol) << c.dims.to_string();
            for (const auto& u : m.factors) EXPECT_LT(test::orthonormality_error(u), test::tolerance<T>(1e-12, 1e-5));
        }
    }
}

TYPED_TEST(HosvdTest, HosvdAndHoeigsSpanTheSameSubspaces) {
    using T = TypeParam;
    // Planted structure plus noise: the subspaces are well separated but not exact.
    Tensor<T> a = test::planted_tensor<T>(Shape{12, 10, 9}, {3, 3, 3}, 8);
    const Tensor<T> noise = test::random_tensor<T>(a.shape(), 9);
    for (std::size_t i = 0; i < a.numel(); ++i) a.data()[i] += T(1e-3) * noise.data()[i];
    const std::vector<std::size_t> ranks{3, 3, 3};
    const TuckerModel<T> s = hosvd<T>(a.view(), ranks, ModeSolver::svd);
    const TuckerModel<T> e = hosvd<T>(a.view(), ranks, ModeSolver::eig);
    for (std::size_t n = 0; n < 3; ++n) {
        // Equal projectors U U^T mean equal subspaces whatever the signs and rotations.
        const std::size_t dim = a.dim(n);
        Tensor<T> ps(Shape{dim, dim}), pe(Shape{dim, dim});
        gemm<T>(Op::none, Op::transpose, T(1), s.factors[n].view(), s.factors[n].view(), T(0), ps.view());
        gemm<T>(Op::none, Op::transpose, T(1), e.factors[n].view(), e.factors[n].view(), T(0), pe.view());
        EXPECT_LT(test::max_abs_difference<T>(ps.view(), pe.view()), test::tolerance<T>(1e-9, 1e-3)) << "mode " << n;
    }
}

TYPED_TEST(HosvdTest, ErrorTargetIsMetAndLooserTargetsGiveSmallerRanks) {
    using T = TypeParam;
    Tensor<T> a = test::planted_tensor<T>(Shape{20, 18, 16}, {8, 8, 8}, 3);
    double previous_nnc = 1e300;
    for (double target : {0.01, 0.1, 0.3, 0.6}) {
        const TuckerModel<T> m = st_hosvd_for_error<T>(a.view(), target);
        EXPECT_LE(relative_error(a, m), target * (1 + 1e-4)) << "target " << target;
        EXPECT_LE(double(m.nnc()), previous_nnc);
        previous_nnc = double(m.nnc());
    }
    EXPECT_LT(previous_nnc, double(TuckerModel<T>{Tensor<T>(Shape{8, 8, 8}), {Tensor<T>(Shape{20, 8}), Tensor<T>(Shape{18, 8}), Tensor<T>(Shape{16, 8})}}.nnc()));
    EXPECT_THROW(st_hosvd_for_error<T>(a.view(), 0.0), InvalidArgument);
    EXPECT_THROW(st_hosvd_for_error<T>(a.view(), 1.5), InvalidArgument);
}

TYPED_TEST(HosvdTest, CoreFromPseudoInversesRecoversTheCoreOfNonOrthogonalFactors) {
    using T = TypeParam;
    // Alg. 7: A = B x U with full-column-rank but non-orthogonal U; B = A x U^+.
    TuckerModel<T> m;
    m.core = test::random_tensor<T>(Shape{3, 2, 4}, 1);
    m.factors = {test::random_tensor<T>(Shape{7, 3}, 2), test::random_tensor<T>(Shape{5, 2}, 3),
                 test::random_tensor<T>(Shape{6, 4}, 4)};
    const Tensor<T> a = reconstruct(m);
    const Tensor<T> core = core_from_pseudo_inverse<T>(a.view(), m.factors);
    EXPECT_LT(test::max_abs_difference<T>(core.view(), m.core.view()), test::tolerance<T>(1e-10, 1e-3));
    // With orthonormal factors the transposes (Alg. 6) give the same core.
    const TuckerModel<T> h = hosvd<T>(a.view(), std::vector<std::size_t>{3, 2, 4});
    const Tensor<T> by_transpose = core_from_orthonormal<T>(a.view(), h.factors);
    const Tensor<T> by_inverse = core_from_pseudo_inverse<T>(a.view(), h.factors);
    EXPECT_LT(test::max_abs_difference<T>(by_transpose.view(), by_inverse.view()), test::tolerance<T>(1e-10, 1e-3));
}

TEST(Hosvd, RanksOutsideTheDimsAreRejected) {
    const Tensor<float> a{4, 5, 6};
    EXPECT_THROW(hosvd<float>(a.view(), std::vector<std::size_t>{5, 2, 2}), InvalidArgument);
    EXPECT_THROW(hosvd<float>(a.view(), std::vector<std::size_t>{0, 2, 2}), InvalidArgument);
    EXPECT_THROW(hosvd<float>(a.view(), std::vector<std::size_t>{2, 2}), InvalidArgument);
}

TEST(TuckerModel, CoefficientCountIsCoreSizePlusFactorSizes) {
    const Tensor<double> a = test::planted_tensor<double>(Shape{10, 12, 14}, {2, 3, 4}, 1);
    const TuckerModel<double> m = hosvd<double>(a.view(), std::vector<std::size_t>{2, 3, 4});
    EXPECT_EQ(m.nnc(), 2u * 3 * 4 + 10 * 2 + 12 * 3 + 14 * 4);
    EXPECT_EQ(m.storage_bytes(), m.nnc() * 8);
    EXPECT_EQ(m.storage_bytes(2), m.nnc() * 2);
}

}  // namespace
}  // namespace tamr
