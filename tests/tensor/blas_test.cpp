#include "tamr/tensor/blas.hpp"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

#include "support/planted.hpp"

namespace tamr {
namespace {

template <class T>
class BlasTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(BlasTest, Scalars);

template <class T>
T op_at(const TensorView<const T>& m, Op op, std::size_t i, std::size_t j) {
    return op == Op::none ? m(i, j) : m(j, i);
}

TYPED_TEST(BlasTest, GemmEqualsTheNaiveProductForEveryTransposeAndStridedViews) {
    using T = TypeParam;
    const std::size_t m = 7, k = 5, n = 3;
    for (Op op_a : {Op::none, Op::transpose})
        for (Op op_b : {Op::none, Op::transpose}) {
            // a and b are sub-boxes of bigger matrices, so their leading dimension exceeds rows.
            const Tensor<T> big_a = test::random_tensor<T>(Shape{10, 10}, 1);
            const Tensor<T> big_b = test::random_tensor<T>(Shape{9, 9}, 2);
            const std::size_t origin[] = {1, 2};
            const std::size_t ea[] = {op_a == Op::none ? m : k, op_a == Op::none ? k : m};
            const std::size_t eb[] = {op_b == Op::none ? k : n, op_b == Op::none ? n : k};
            TensorView<const T> a = big_a.view().sub_box(origin, ea);
            TensorView<const T> b = big_b.view().sub_box(origin, eb);
            Tensor<T> c = test::random_tensor<T>(Shape{m, n}, 3);
            const Tensor<T> c0 = c;
            gemm<T>(op_a, op_b, T(2), a, b, T(0.5), c.view());
            for (std::size_t i = 0; i < m; ++i)
                for (std::size_t j = 0; j < n; ++j) {
                    double expected = 0.5 * double(c0(i, j));
                    for (std::size_t p = 0; p < k; ++p)
                        expected += 2.0 * double(op_at(a, op_a, i, p)) * double(op_at(b, op_b, p, j));
                    EXPECT_NEAR(c(i, j), expected, test::tolerance<T>(1e-12, 1e-4));
                }
        }
}

TYPED_TEST(BlasTest, GemmRejectsMismatchedShapes) {
    using T = TypeParam;
    Tensor<T> a{3, 4}, b{5, 2}, c{3, 2};
    EXPECT_THROW(gemm<T>(Op::none, Op::none, T(1), a.view(), b.view(), T(0), c.view()), InvalidArgument);
}

TYPED_TEST(BlasTest, SyrkIsTheSymmetricGramOfBothSides) {
    using T = TypeParam;
    const Tensor<T> a = test::random_tensor<T>(Shape{6, 4}, 9);
    for (Op op : {Op::none, Op::transpose}) {
        const std::size_t n = op == Op::none ? 6 : 4;
        Tensor<T> g(Shape{n, n}), reference(Shape{n, n});
        syrk<T>(op, T(1), a.view(), T(0), g.view());
        gemm<T>(op, op == Op::none ? Op::transpose : Op::none, T(1), a.view(), a.view(), T(0), reference.view());
        EXPECT_LT(test::max_abs_difference<T>(g.view(), reference.view()), test::tolerance<T>(1e-12, 1e-5));
    }
}

TEST(BlasThreads, ScopedThreadCountIsRestored) {
    const int before = blas_threads();
    {
        ScopedBlasThreads one(1);
        EXPECT_EQ(blas_threads(), 1);
    }
    EXPECT_EQ(blas_threads(), before);
}

TEST(BlasThreads, ConcurrentScopesRestoreTheCountOfBeforeAllOfThem) {
    // Each saved and restored the count on its own: interleaved, the last restore could be
    // another scope's 1, and the process stayed single-threaded for good.
    set_blas_threads(2);
    const int before = blas_threads();
    std::vector<std::thread> threads;
    for (int t = 0; t < 8; ++t)
        threads.emplace_back([t] {
            for (int i = 0; i < 200; ++i) {
                ScopedBlasThreads one(1);
                EXPECT_EQ(blas_threads(), 1);
                if ((i + t) % 7 == 0) std::this_thread::yield();
            }
        });
    for (auto& t : threads) t.join();
    EXPECT_EQ(blas_threads(), before);
}

}  // namespace
}  // namespace tamr
