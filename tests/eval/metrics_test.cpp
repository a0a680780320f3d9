#include "tamr/eval/metrics.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(Metrics, RmseSnrAndPsnrFollowTheirDefinitions) {
    Tensor<float> a{2, 2, 1}, b{2, 2, 1};
    const float va[] = {0, 2, 4, 6}, vb[] = {1, 2, 4, 5};
    for (int i = 0; i < 4; ++i) a.data()[i] = va[i], b.data()[i] = vb[i];
    const ErrorAccumulator e = compare(a.view(), b.view());
    const double rmse = std::sqrt(2.0 / 4);
    EXPECT_DOUBLE_EQ(e.rmse(), rmse);
    EXPECT_DOUBLE_EQ(e.max_error(), 1.0);
    EXPECT_NEAR(e.psnr_db(), 20 * std::log10(6.0 / rmse), 1e-12);
    EXPECT_NEAR(e.snr_db(), 20 * std::log10(std::sqrt((0 + 4 + 16 + 36) / 4.0) / rmse), 1e-12);
    EXPECT_TRUE(std::isinf(compare(a.view(), a.view()).psnr_db()));
    Tensor<float> c{4, 1, 1};
    EXPECT_THROW(compare(a.view(), c.view()), InvalidArgument);
}

TEST(Metrics, SlabByslabAccumulationEqualsTheWhole) {
    Tensor<float> a{5, 4, 3}, b{5, 4, 3};
    for (std::size_t i = 0; i < a.numel(); ++i) a.data()[i] = float(i % 7) - 2.f, b.data()[i] = float(i % 5);
    const ErrorAccumulator whole = compare(a.view(), b.view());
    ErrorAccumulator parts;
    for (std::size_t z = 0; z < 3; ++z) parts.add(a.data() + 20 * z, b.data() + 20 * z, 20);
    EXPECT_DOUBLE_EQ(parts.rmse(), whole.rmse());
    EXPECT_DOUBLE_EQ(parts.psnr_db(), whole.psnr_db());
    EXPECT_EQ(parts.value_min(), -2.0);
    EXPECT_EQ(parts.value_max(), 4.0);
}

TEST(Metrics, FeatureRangeRmseCountsTheVoxelsWhoseReconstructionIsInTheRange) {
    Tensor<float> a{5, 1, 1}, b{5, 1, 1};
    const float va[] = {0, 10, 20, 30, 40}, vb[] = {1, 12, 19, 35, 40};
    for (int i = 0; i < 5; ++i) a.data()[i] = va[i], b.data()[i] = vb[i];
    // Reconstructions 12 and 19 lie in [10, 20]; errors 2 and 1.
    const ErrorAccumulator e = compare(a.view(), b.view(), 10, 20);
    EXPECT_EQ(e.feature_count(), 2u);
    EXPECT_DOUBLE_EQ(e.feature_rmse(), std::sqrt((4.0 + 1.0) / 2));
    EXPECT_DOUBLE_EQ(e.rmse(), std::sqrt((1 + 4 + 1 + 25 + 0) / 5.0));
    EXPECT_EQ(compare(a.view(), b.view()).feature_count(), 0u);
    EXPECT_THROW(ErrorAccumulator(3, 2), InvalidArgument);
}

}  // namespace
}  // namespace tamr
