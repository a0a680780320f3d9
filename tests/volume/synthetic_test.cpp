#include "tamr/volume/synthetic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

TEST(Synthetic, MarschnerLobbMatchesTheAnalyticFormulaAndRange) {
    const Tensor<float> v = marschner_lobb(Shape{21, 21, 21});
    const ValueRange range = value_range<float>(v.view());
    EXPECT_GE(range.min, 0.0);
    EXPECT_LE(range.max, 1.0);
    // At the centre (0,0,0): rho = cos(2 pi 6 cos 0) = 1, value = (1 + 0.25 * 2) / 2.5 = 0.6.
    EXPECT_NEAR(v(10, 10, 10), 0.6, 1e-6);
    // At z = 1 the sine term is 1: (0.25 (1 + rho)) / 2.5 with r = 0 gives 0.2.
    EXPECT_NEAR(v(10, 10, 20), 0.2, 1e-6);
}

TEST(Synthetic, BlobsAreDeterministicForASeedAndDifferAcrossSeeds) {
    const Tensor<float> a = blobs_volume(Shape{16, 12, 10}, 3), b = blobs_volume(Shape{16, 12, 10}, 3),
                        c = blobs_volume(Shape{16, 12, 10}, 4);
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.numel() * sizeof(float)), 0);
    EXPECT_NE(std::memcmp(a.data(), c.data(), a.numel() * sizeof(float)), 0);
    EXPECT_THROW(blobs_volume(Shape{4, 4}), InvalidArgument);
}

}  // namespace
}  // namespace tamr
