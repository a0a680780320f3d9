#include "tamr/tucker/hooi.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

TEST(Hooi, FitNeverDecreasesAndIsAtLeastTheHosvdFit) {
    // Noisy data of no exact low rank, so the iteration has work to do.
    Tensor<double> a = test::planted_tensor<double>(Shape{15, 13, 11}, {6, 6, 6}, 2);
    const Tensor<double> noise = test::random_tensor<double>(a.shape(), 3);
    for (std::size_t i = 0; i < a.numel(); ++i) a.data()[i] += 0.3 * noise.data()[i];
    const std::vector<std::size_t> ranks{3, 4, 2};
    const double norm2 = squared_norm<double>(a.view());
    const TuckerModel<double> h = hosvd<double>(a.view(), ranks);
    const double hosvd_fit = tucker_fit(norm2, squared_norm<double>(h.core.view()));
    for (Init init : {Init::hosvd, Init::random})
        for (ModeSolver solver : {ModeSolver::eig, ModeSolver::svd}) {
            HooiOptions options;
            options.init = init;
            options.solver = solver;
            options.tolerance = 1e-12;
            options.max_iterations = 25;
            std::vector<double> reported;
            options.on_iteration = [&](std::size_t it, double fit) {
                EXPECT_EQ(it, reported.size() + 1);
                reported.push_back(fit);
            };
            const HooiResult<double> r = hooi<double>(a.view(), ranks, options);
            EXPECT_EQ(reported, r.fits);
            ASSERT_GE(r.fits.size(), 2u);
            for (std::size_t i = 1; i < r.fits.size(); ++i) EXPECT_GE(r.fits[i], r.fits[i - 1] - 1e-12);
            if (init == Init::hosvd) EXPECT_GE(r.fits.front(), hosvd_fit - 1e-12);
            EXPECT_GE(r.fits.back(), hosvd_fit - 1e-12);
            // The reported fit is the true one: 1 - ||A - A~|| / ||A||.
            const Tensor<double> back = reconstruct(r.model);
            EXPECT_NEAR(r.fits.back(), 1 - (distance<double, double>(a.view(), back.view())) / std::sqrt(norm2), 1e-9);
        }
}

TEST(Hooi, StopsWhenTheFitChangeFallsBelowTheTolerance) {
    const Tensor<double> a = test::planted_tensor<double>(Shape{10, 10, 10}, {3, 3, 3}, 4);
    HooiOptions options;
    options.max_iterations = 10;
    const HooiResult<double> r = hooi<double>(a.view(), std::vector<std::size_t>{3, 3, 3}, options);
    // Exact rank: converged after the first iteration, confirmed by the second.
    EXPECT_LE(r.fits.size(), 3u);
    EXPECT_NEAR(r.fits.back(), 1.0, 1e-8);
    options.max_iterations = 1;
    EXPECT_EQ(hooi<double>(a.view(), std::vector<std::size_t>{2, 2, 2}, options).fits.size(), 1u);
}

// De Lathauwer, De Moor, Vandewalle 2000b: the rank-(2,2,1) approximation of a 3x2x2 tensor.
// The paper prints U1, U2, U3 to four digits and the core entries 10.1473 and -2.7607.
TEST(Hooi, ReproducesThePublishedRank221ExampleOfDeLathauwer2000b) {
    Tensor<double> a{3, 2, 2};
    // Frontal slices as printed in the paper, row by row: [0 1; 2 3; 4 5] and [-1 4; -2 -5; 3 -6].
    const double slices[2][3][2] = {{{0, 1}, {2, 3}, {4, 5}}, {{-1, 4}, {-2, -5}, {3, -6}}};
    for (std::size_t k = 0; k < 2; ++k)
        for (std::size_t i = 0; i < 3; ++i)
            for (std::size_t j = 0; j < 2; ++j) a(i, j, k) = slices[k][i][j];
    HooiOptions options;
    options.init = Init::hosvd;
    options.tolerance = 1e-12;
    options.max_iterations = 50;
    const HooiResult<double> r = hooi<double>(a.view(), std::vector<std::size_t>{2, 2, 1}, options);
    const double u1[3][2] = {{-0.2789, -0.4141}, {0.5984, -0.7806}, {0.7511, 0.4681}};
    const double u2[2][2] = {{0.0982, -0.9952}, {0.9952, 0.0982}};
    const double u3[2] = {0.5105, -0.8599};
    // The core's diagonal magnitudes; its signs follow the column signs chosen.
    const double core[2] = {10.1473, 2.7607};
    // Columns are defined up to sign: compare each column with the sign that matches best.
    auto check_column = [](const Tensor<double>& u, std::size_t col, auto&& published) {
        double same = 0, flipped = 0;
        for (std::size_t i = 0; i < u.dim(0); ++i) {
            same = std::max(same, std::abs(u(i, col) - published(i)));
            flipped = std::max(flipped, std::abs(u(i, col) + published(i)));
        }
        EXPECT_LT(std::min(same, flipped), 1e-4) << "column " << col;
        return same < flipped ? 1.0 : -1.0;
    };
    const double s10 = check_column(r.model.factors[0], 0, [&](std::size_t i) { return u1[i][0]; });
    const double s11 = check_column(r.model.factors[0], 1, [&](std::size_t i) { return u1[i][1]; });
    const double s20 = check_column(r.model.factors[1], 0, [&](std::size_t i) { return u2[i][0]; });
    const double s21 = check_column(r.model.factors[1], 1, [&](std::size_t i) { return u2[i][1]; });
    const double s3 = check_column(r.model.factors[2], 0, [&](std::size_t i) { return u3[i]; });
    EXPECT_NEAR(std::abs(r.model.core(0, 0, 0)), core[0], 1e-4);
    EXPECT_NEAR(std::abs(r.model.core(1, 1, 0)), core[1], 1e-4);
    // With the columns signed as printed, the core is positive on the diagonal.
    EXPECT_GT(r.model.core(0, 0, 0) * s10 * s20 * s3, 0);
    EXPECT_GT(r.model.core(1, 1, 0) * s11 * s21 * s3, 0);
    EXPECT_NEAR(r.model.core(0, 1, 0), 0.0, 1e-9);
    EXPECT_NEAR(r.model.core(1, 0, 0), 0.0, 1e-9);
}

TEST(Hooi, FloatAndDoubleAgreeOnNoisyData) {
    Tensor<double> a = test::planted_tensor<double>(Shape{16, 14, 12}, {4, 4, 4}, 6);
    const Tensor<double> noise = test::random_tensor<double>(a.shape(), 7);
    for (std::size_t i = 0; i < a.numel(); ++i) a.data()[i] += 0.05 * noise.data()[i];
    const Tensor<float> af = Tensor<float>::from(a.view());
    const std::vector<std::size_t> ranks{4, 4, 4};
    const HooiResult<double> d = hooi<double>(a.view(), ranks);
    const HooiResult<float> f = hooi<float>(af.view(), ranks);
    EXPECT_NEAR(d.fits.back(), f.fits.back(), 1e-4);
}

}  // namespace
}  // namespace tamr
