#include "tamr/eval/zfp_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tamr/core/error.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

TEST(Zfp, FixedAccuracyKeepsTheToleranceOnOddDims) {
    const Tensor<float> v = marschner_lobb(Shape{37, 29, 70});
    for (const double tolerance : {1e-2, 1e-4}) {
        const ZfpVolume z = zfp_compress(v.view(), {ZfpSettings::Mode::accuracy, tolerance}, 16);
        EXPECT_EQ(z.chunks.size(), 5u);  // 70 slices in slabs of 16
        Tensor<float> back(v.shape());
        zfp_decompress(z, back.data());
        double worst = 0;
        for (std::size_t i = 0; i < v.numel(); ++i) worst = std::max(worst, double(std::abs(back.data()[i] - v.data()[i])));
        EXPECT_LE(worst, tolerance);
        EXPECT_GT(worst, 0.0);
    }
}

TEST(Zfp, FixedRateSpendsItsBitsAndMoreBitsErrLess) {
    const Tensor<float> v = marschner_lobb(Shape{32, 32, 64});
    double previous = INFINITY;
    for (const double rate : {2.0, 4.0, 8.0, 16.0}) {
        const ZfpVolume z = zfp_compress(v.view(), {ZfpSettings::Mode::rate, rate});
        EXPECT_NEAR(z.bits_per_voxel(), rate, 0.05 * rate);
        Tensor<float> back(v.shape());
        zfp_decompress(z, back.data());
        const double rmse = compare(v.view(), back.view()).rmse();
        EXPECT_LT(rmse, previous);
        previous = rmse;
    }
    EXPECT_THROW(zfp_compress(v.view(), {ZfpSettings::Mode::rate, 0.0}), InvalidArgument);
    EXPECT_THROW(zfp_compress(v.view(), {ZfpSettings::Mode::accuracy, -1.0}), InvalidArgument);
}

// A lossless tamr file is compared with ZFP's reversible mode: exact, in more bits than any
// tolerance takes.
TEST(Zfp, AnInfinitePsnrIsTheReversibleMode) {
    const Tensor<float> v = marschner_lobb(Shape{32, 24, 20});
    const ZfpVolume z = zfp_at_psnr(v.view(), INFINITY);
    EXPECT_EQ(z.settings.mode, ZfpSettings::Mode::reversible);
    Tensor<float> back(v.shape());
    zfp_decompress(z, back.data());
    for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_EQ(back.data()[i], v.data()[i]) << i;
    EXPECT_GT(z.bits_per_voxel(), zfp_at_psnr(v.view(), 60).bits_per_voxel());
    EXPECT_THROW(zfp_at_psnr(v.view(), std::nan("")), InvalidArgument);
}

}  // namespace
}  // namespace tamr
