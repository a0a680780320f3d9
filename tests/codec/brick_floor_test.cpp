// Brick floors (docs/decisions.md, "Brick floors"): the choice lowers the inner error and never
// raises it, margins separate rounded values, the border is not what is optimized.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tamr/codec/brick_floor.hpp"

namespace tamr {
namespace {

using Inner = std::array<std::array<std::size_t, 2>, 3>;

// Squared error over the inner box as extraction writes it (rounded to `type`).
double inner_error(const Tensor<float>& original, const Tensor<float>& decoded, const Inner& in, DType type) {
    double sum = 0;
    for (std::size_t z = in[2][0]; z < in[2][1]; ++z)
        for (std::size_t y = in[1][0]; y < in[1][1]; ++y)
            for (std::size_t x = in[0][0]; x < in[0][1]; ++x) {
                const double e = double(original(x, y, z)) - as_sample(decoded(x, y, z), type);
                sum += e * e;
            }
    return sum;
}

Tensor<float> floored(Tensor<float> t, const BrickFloor& f) {
    apply_floor(f, t.data(), t.numel());
    return t;
}

// A CT-like brick: background exactly 0 below a plane, tissue of 40..80 above, decoded with
// ringing of +-`ring` (uniform) everywhere.
struct Case {
    Tensor<float> original{Shape{16, 16, 16}}, decoded{Shape{16, 16, 16}};
};
Case background_and_tissue(float ring, unsigned seed) {
    Case c;
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> tissue(40.f, 80.f), noise(-ring, ring);
    for (std::size_t z = 0; z < 16; ++z)
        for (std::size_t y = 0; y < 16; ++y)
            for (std::size_t x = 0; x < 16; ++x) {
                const float v = x + y < 14 ? 0.f : std::round(tissue(rng));
                c.original(x, y, z) = v;
                c.decoded(x, y, z) = v + noise(rng);
            }
    return c;
}

const Inner kAll{{{0, 16}, {0, 16}, {0, 16}}};

TEST(BrickFloor, SnapsRingingBackToTheBackgroundOfAnIntegerBrick) {
    const Case c = background_and_tissue(3.f, 1);
    const BrickFloor f = choose_floor(c.original.view(), c.decoded.view(), kAll, DType::u8);
    ASSERT_TRUE(f.active);
    EXPECT_EQ(f.value, 0.f);
    // Every background voxel rounds to at most 3 and every tissue voxel to at least 37: the
    // best margin lies between, at a whole unit plus a half.
    EXPECT_GE(f.margin, 3.5f);
    EXPECT_LE(f.margin, 37.5f);
    EXPECT_EQ(f.margin - std::floor(f.margin), 0.5f);
    const Tensor<float> snapped = floored(c.decoded, f);
    double tissue = 0, background = 0;
    for (std::size_t z = 0; z < 16; ++z)
        for (std::size_t y = 0; y < 16; ++y)
            for (std::size_t x = 0; x < 16; ++x) {
                const double e = c.original(x, y, z) - as_sample(snapped(x, y, z), DType::u8);
                (c.original(x, y, z) == 0 ? background : tissue) += e * e;
            }
    EXPECT_EQ(background, 0.0);
    EXPECT_NEAR(tissue, inner_error(c.original, c.decoded, kAll, DType::u8) - [&] {
        double b = 0;  // what the background contributed before
        for (std::size_t i = 0; i < c.original.numel(); ++i)
            if (c.original.data()[i] == 0) {
                const double e = as_sample(c.decoded.data()[i], DType::u8);
                b += e * e;
            }
        return b;
    }(), 1e-9);
}

TEST(BrickFloor, NeverRaisesTheInnerErrorAndIsInactiveWhereNothingIsGained) {
    for (unsigned seed = 0; seed < 40; ++seed) {
        const Case c = background_and_tissue(0.5f + float(seed % 8), seed);
        for (const DType type : {DType::u8, DType::i16, DType::f32}) {
            const BrickFloor f = choose_floor(c.original.view(), c.decoded.view(), kAll, type);
            const double before = inner_error(c.original, c.decoded, kAll, type);
            const double after = inner_error(c.original, floored(c.decoded, f), kAll, type);
            EXPECT_LE(after, before) << "seed " << seed;
            if (f.active) EXPECT_LT(after, before) << "seed " << seed << ": a floor that gains nothing";
        }
    }
    // Decoded exactly: nothing to gain.
    const Case c = background_and_tissue(0.f, 3);
    EXPECT_FALSE(choose_floor(c.original.view(), c.original.view(), kAll, DType::f32).active);
    // A flat brick: no margin at all.
    Tensor<float> flat(Shape{4, 4, 4});
    flat.fill(7.f);
    EXPECT_FALSE(choose_floor(flat.view(), flat.view(), Inner{{{0, 4}, {0, 4}, {0, 4}}}, DType::u8).active);
}

TEST(BrickFloor, AFloatBrickClampsItsUndershootAtMarginZeroWhenThatIsAllThatPays) {
    // A smooth ramp from 10 decoded 0.01 too low everywhere: only the voxels below 10 (the
    // undershoot at the bottom) gain from snapping, anything above the ramp's start loses.
    Tensor<float> original(Shape{8, 8, 8}), decoded(Shape{8, 8, 8});
    for (std::size_t i = 0; i < original.numel(); ++i) {
        original.data()[i] = 10.f + float(i % 8);
        decoded.data()[i] = original.data()[i] - 0.01f;
    }
    const BrickFloor f = choose_floor(original.view(), decoded.view(), Inner{{{0, 8}, {0, 8}, {0, 8}}}, DType::f32);
    ASSERT_TRUE(f.active);
    EXPECT_EQ(f.value, 10.f);
    EXPECT_EQ(f.margin, 0.f);
}

TEST(BrickFloor, OnlyTheInnerVoxelsChooseIt) {
    // The background lies outside the inner box (x < 8) only: there the snap would pay, but
    // extraction never reads it, so the floor is chosen on the tissue alone: none.
    Case c = background_and_tissue(3.f, 5);
    const Inner tissue_only{{{8, 16}, {8, 16}, {0, 16}}};  // x + y >= 16 > 14: all tissue
    const BrickFloor f = choose_floor(c.original.view(), c.decoded.view(), tissue_only, DType::u8);
    EXPECT_FALSE(f.active) << "margin " << f.margin;
    EXPECT_LE(inner_error(c.original, floored(c.decoded, f), tissue_only, DType::u8),
              inner_error(c.original, c.decoded, tissue_only, DType::u8));
}

TEST(BrickFloor, ApplyingIsACompareAndInactiveChangesNothing) {
    std::vector<float> v{-1.f, 0.f, 0.49f, 0.5f, 2.f, NAN};
    std::vector<float> same = v;
    apply_floor(BrickFloor{}, same.data(), same.size());
    for (std::size_t i = 0; i + 1 < v.size(); ++i) EXPECT_EQ(same[i], v[i]);
    EXPECT_TRUE(std::isnan(same.back()));
    apply_floor(BrickFloor{true, 0.f, 0.5f}, v.data(), v.size());
    EXPECT_EQ(v[0], 0.f);
    EXPECT_EQ(v[1], 0.f);
    EXPECT_EQ(v[2], 0.f);
    EXPECT_EQ(v[3], 0.5f);  // at the limit: kept
    EXPECT_EQ(v[4], 2.f);
    EXPECT_EQ(BrickFloor{}.limit(), -INFINITY);
}

}  // namespace
}  // namespace tamr
