#include "tamr/volume/block_average.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

// The mean of the voxels of each block, computed the slow way, in double.
Tensor<double> brute_force(const Tensor<float>& v, std::size_t f) {
    const Dims3 o = block_average_dims({v.dim(0), v.dim(1), v.dim(2)}, f);
    Tensor<double> sum(Shape{o[0], o[1], o[2]}), count(Shape{o[0], o[1], o[2]});
    for (std::size_t z = 0; z < v.dim(2); ++z)
        for (std::size_t y = 0; y < v.dim(1); ++y)
            for (std::size_t x = 0; x < v.dim(0); ++x) {
                sum(x / f, y / f, z / f) += v(x, y, z);
                count(x / f, y / f, z / f) += 1;
            }
    for (std::size_t i = 0; i < sum.numel(); ++i) sum.data()[i] /= count.data()[i];
    return sum;
}

Tensor<float> ramp(std::size_t X, std::size_t Y, std::size_t Z) {
    Tensor<float> v(Shape{X, Y, Z});
    for (std::size_t z = 0; z < Z; ++z)
        for (std::size_t y = 0; y < Y; ++y)
            for (std::size_t x = 0; x < X; ++x) v(x, y, z) = float(std::sin(0.3 * x) + 0.1 * y * y - 2.0 * z + 0.01 * x * z);
    return v;
}

TEST(BlockAverage, EveryBlockIsTheMeanOfTheVoxelsItHoldsAlsoAtOddEdges) {
    for (const std::size_t f : {1u, 2u, 3u, 5u}) {
        const Tensor<float> v = ramp(11, 8, 7);
        const Tensor<float> a = block_average(v.view(), f);
        const Tensor<double> want = brute_force(v, f);
        ASSERT_EQ(a.shape(), want.shape()) << "factor " << f;
        for (std::size_t i = 0; i < a.numel(); ++i) EXPECT_NEAR(a.data()[i], want.data()[i], 1e-4) << "factor " << f << " voxel " << i;
    }
}

TEST(BlockAverage, DimsAreRoundedUp) {
    EXPECT_EQ(block_average_dims({11, 8, 1}, 2), (Dims3{6, 4, 1}));
    EXPECT_EQ(block_average_dims({11, 8, 7}, 3), (Dims3{4, 3, 3}));
    EXPECT_THROW(block_average_dims({1, 1, 1}, 0), InvalidArgument);
}

TEST(BlockAverage, SlicesMayLieAnywhereAndTheOutputMustFit) {
    const Tensor<float> v = ramp(9, 5, 3);
    // The slices in reverse memory order through the pointer list: same as the tensor reversed.
    std::vector<const float*> slices{v.data() + 2 * 45, v.data() + 45, v.data()};
    std::vector<float> out(5 * 3 * 2);
    block_average(slices, 9, 5, 2, out);
    Tensor<float> reversed(Shape{9, 5, 3});
    for (std::size_t z = 0; z < 3; ++z)
        for (std::size_t i = 0; i < 45; ++i) reversed.data()[45 * z + i] = v.data()[45 * (2 - z) + i];
    const Tensor<float> want = block_average(reversed.view(), 2);
    for (std::size_t i = 0; i < out.size(); ++i) EXPECT_EQ(out[i], want.data()[i]);
    std::vector<float> small(out.size() - 1);
    EXPECT_THROW(block_average(slices, 9, 5, 2, small), InvalidArgument);
}

}  // namespace
}  // namespace tamr
