#include "tamr/tensor/ttm.hpp"

#include <gtest/gtest.h>

#include <algorithm>

#include "support/planted.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {
namespace {

template <class T>
class TtmTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TtmTest, Scalars);

// out(i_1..J..i_N) = sum_k op(m)(j, k) a(i_1..k..i_N), by loops over the elements.
template <class T>
Tensor<T> naive_ttm(const Tensor<T>& a, std::size_t mode, const Tensor<T>& m, Op op) {
    const std::size_t rows = op == Op::none ? m.dim(0) : m.dim(1);
    Shape shape = a.shape();
    shape[mode] = rows;
    Tensor<T> out(shape);
    std::vector<std::size_t> index(a.order(), 0), source(a.order());
    for (std::size_t e = 0; e < out.numel(); ++e) {
        std::size_t rest = e;
        for (std::size_t n = 0; n < a.order(); ++n) {
            index[n] = rest % shape[n];
            rest /= shape[n];
        }
        double sum = 0;
        source = index;
        for (std::size_t k = 0; k < a.dim(mode); ++k) {
            source[mode] = k;
            const T w = op == Op::none ? m(index[mode], k) : m(k, index[mode]);
            sum += double(w) * double(a.view().at(source));
        }
        out.data()[e] = static_cast<T>(sum);
    }
    return out;
}

TYPED_TEST(TtmTest, EveryModeOfOrderThreeAndFourEqualsTheNaiveLoop) {
    using T = TypeParam;
    // Odd sizes; the 40-slice middle modes and the >1024-column first/last modes exercise the
    // thread-pool paths.
    for (const Shape& shape : {Shape{5, 7, 3}, Shape{9, 7, 40}, Shape{3, 4, 5, 6}, Shape{5, 41, 31}, Shape{41, 31, 5}}) {
        const Tensor<T> a = test::random_tensor<T>(shape, 11);
        for (std::size_t mode = 0; mode < shape.order(); ++mode)
            for (Op op : {Op::none, Op::transpose}) {
                const std::size_t j = 4;
                const Tensor<T> m = test::random_tensor<T>(op == Op::none ? Shape{j, shape[mode]} : Shape{shape[mode], j}, mode + 3);
                const Tensor<T> fast = ttm<T>(a.view(), mode, m.view(), op);
                const Tensor<T> slow = naive_ttm(a, mode, m, op);
                ASSERT_EQ(fast.shape(), slow.shape());
                EXPECT_LT(test::max_abs_difference<T>(fast.view(), slow.view()), test::tolerance<T>(1e-12, 1e-4))
                    << "shape " << shape.to_string() << " mode " << mode;
            }
    }
}

// A middle mode whose slices exceed 64 MFLOP (1100 x 1024 times 32 columns) is cut into row
// blocks fixed by the shape: right, and the same bits whatever the pool's thread count (it
// used to run on multithreaded BLAS, whose cuts moved with the threads; issue 18).
TEST(Ttm, BigMiddleModeSlicesGiveTheSameBitsWhateverTheThreads) {
    const Tensor<float> a = test::random_tensor<float>(Shape{1100, 1024, 2}, 5);
    const Tensor<float> m = test::random_tensor<float>(Shape{1024, 32}, 6);
    const std::size_t threads = default_thread_pool().size();
    const int blas = blas_threads();
    set_default_thread_count(1);  // as --threads 1 does: the pool and BLAS
    set_blas_threads(1);
    const Tensor<float> one = ttm<float>(a.view(), 1, m.view(), Op::transpose);
    set_default_thread_count(3);
    set_blas_threads(3);
    const Tensor<float> three = ttm<float>(a.view(), 1, m.view(), Op::transpose);
    set_default_thread_count(threads);
    set_blas_threads(blas);
    ASSERT_EQ(one.shape(), (Shape{1100, 32, 2}));
    EXPECT_TRUE(std::equal(one.data(), one.data() + one.numel(), three.data()));
    const Tensor<float> slow = naive_ttm(a, 1, m, Op::transpose);
    EXPECT_LT(test::max_abs_difference<float>(one.view(), slow.view()), 1e-3);
}

TYPED_TEST(TtmTest, MismatchedMatrixOrResultIsRejected) {
    using T = TypeParam;
    const Tensor<T> a{4, 5, 6};
    const Tensor<T> m{3, 7};
    EXPECT_THROW(ttm<T>(a.view(), 1, m.view(), Op::none), InvalidArgument);
    EXPECT_THROW(ttm<T>(a.view(), 3, m.view(), Op::none), InvalidArgument);
    const Tensor<T> ok{3, 5};
    Tensor<T> wrong{4, 4, 6};
    EXPECT_THROW(ttm<T>(a.view(), 1, ok.view(), Op::none, wrong.view()), InvalidArgument);
}

TYPED_TEST(TtmTest, MultiTtmIsOrderIndependent) {
    using T = TypeParam;
    const Tensor<T> a = test::random_tensor<T>(Shape{6, 8, 5}, 2);
    const Tensor<T> u0 = test::random_tensor<T>(Shape{6, 2}, 3), u1 = test::random_tensor<T>(Shape{8, 3}, 4),
                    u2 = test::random_tensor<T>(Shape{5, 4}, 5);
    const TensorView<const T> views[] = {u0.view(), u1.view(), u2.view()};
    const Tensor<T> fast = multi_ttm<T>(a.view(), views, Op::transpose);
    const Tensor<T> chain = ttm<T>(ttm<T>(ttm<T>(a.view(), 2, u2.view(), Op::transpose).view(), 1, u1.view(), Op::transpose).view(), 0, u0.view(), Op::transpose);
    EXPECT_LT(test::max_abs_difference<T>(fast.view(), chain.view()), test::tolerance<T>(1e-12, 1e-4));
}

TEST(Ttm, CheapestOrderShrinksTheMostFirstAndGrowsTheMostLast) {
    const std::size_t from[] = {100, 100, 100}, shrink[] = {50, 10, 80};
    const auto order = cheapest_mode_order(from, shrink);
    EXPECT_EQ(order, (std::vector<std::size_t>{1, 0, 2}));
    const std::size_t core[] = {8, 16, 4}, full[] = {64, 64, 64};
    // Growing: the mode with the smallest growth (16 -> 64) first, the largest (4 -> 64) last.
    EXPECT_EQ(cheapest_mode_order(core, full), (std::vector<std::size_t>{1, 0, 2}));
}

}  // namespace
}  // namespace tamr
