// Feature-scale LOD selection (Alg. 15) and the composed volume it shows.
#include "tamr/render/lod_selection.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "support/containers.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

struct Model2Data {
    test::TempDir dir;
    Tensor<float> volume = blobs_volume(Shape{70, 60, 50}, 6);
    std::shared_ptr<const ContainerReader> reader;
    Model2Data() {
        GlobalBuildOptions b;
        b.inner = 16;
        b.border = 3;
        b.rank = 8;
        b.lod_ranks = {2, 4, 6, 8};
        reader = test::build_container(dir, volume, b, "g.tamr");
    }
};

// One container for the suite (its build is the slow part).
const Model2Data& model2() {
    static const Model2Data m;
    return m;
}

// Every full-resolution voxel lies in exactly one chosen brick's inner region.
void expect_tiling(const ContainerReader& r, const std::vector<LodChoice>& choices) {
    const Octree& o = r.octree();
    std::uint64_t covered = 0;
    for (const LodChoice& c : choices) {
        std::uint64_t n = 1;
        for (std::size_t a = 0; a < 3; ++a) {
            const std::size_t span = o.inner() << c.brick.level;
            n *= std::min(o.dims()[a], (c.brick.position[a] + 1) * span) - c.brick.position[a] * span;
        }
        covered += n;
    }
    EXPECT_EQ(covered, std::uint64_t(o.dims()[0]) * o.dims()[1] * o.dims()[2]);
    std::set<std::uint64_t> nodes;
    for (const LodChoice& c : choices) EXPECT_TRUE(nodes.insert(o.node_id(c.brick)).second);
}

TEST(LodSelection, TheFeatureScaleMovesBetweenTheRootAndTheLeaves) {
    const Model2Data& m = model2();
    const ContainerReader& r = *m.reader;
    const auto coarse = select_lod(r, {1e9});
    ASSERT_EQ(coarse.size(), 1u);
    EXPECT_EQ(coarse[0].brick.level, r.octree().level_count() - 1);
    EXPECT_EQ(coarse[0].rank, 2u);
    const auto fine = select_lod(r, {0.0});
    EXPECT_EQ(fine.size(), r.octree().brick_count(0));
    for (const auto& c : fine) EXPECT_EQ(c.brick.level, 0u);
    // In between: a mixture, and each brick at the smallest LOD rank that meets the scale.
    double mean = 0;
    for (std::uint64_t i = 0; i < r.brick_count(); ++i) mean += r.entry(i).lod_errors[1];
    mean /= double(r.brick_count());
    const auto mid = select_lod(r, {mean});
    std::set<std::uint32_t> levels;
    for (const auto& c : mid) {
        levels.insert(c.brick.level);
        const BrickEntry& e = r.entry(c.brick);
        for (std::size_t k = 0; k < 4; ++k)
            if (r.header().lod_ranks[k] < c.rank) EXPECT_GT(e.lod_errors[k], mean);
    }
    EXPECT_GE(levels.size(), 2u);
    for (const auto* s : {&coarse, &fine, &mid}) expect_tiling(r, *s);
    // The render budget caps the refinement.
    LodOptions capped{0.0};
    capped.max_bricks = 10;
    EXPECT_LE(select_lod(r, capped).size(), 10u);
    EXPECT_THROW(select_lod(r, {-1.0}), InvalidArgument);
    // The budget is spent level by level: every chosen brick is of the two finest levels reached.
    for (const std::size_t budget : {std::size_t{3}, std::size_t{10}, std::size_t{20}}) {
        LodOptions b{0.0};
        b.max_bricks = budget;
        const auto choices = select_lod(r, b);
        std::uint32_t lo = ~0u, hi = 0;
        for (const LodChoice& c : choices) lo = std::min(lo, c.brick.level), hi = std::max(hi, c.brick.level);
        EXPECT_LE(hi - lo, 1u) << budget;
        EXPECT_LE(choices.size(), budget);
        expect_tiling(r, choices);
    }
}

TEST(LodSelection, SmallOnScreenBricksStayCoarse) {
    const Model2Data& m = model2();
    RenderSettings far;
    far.width = far.height = 64;
    far.camera.distance = 40;  // the volume is a few pixels wide
    // The root meets this scale at its full rank but not at the smallest: without a view it is
    // refined, seen from far away it is small on the screen and stays.
    const BrickEntry& root = m.reader->entry(m.reader->brick_count() - 1);
    ASSERT_GT(root.lod_errors[0], root.lod_errors[3]);
    const double eps = root.lod_errors[3];
    EXPECT_GT(select_lod(*m.reader, {eps}).size(), 1u);
    const auto far_view = select_lod(*m.reader, {eps}, &far);
    ASSERT_EQ(far_view.size(), 1u);
    EXPECT_EQ(far_view[0].rank, 8u);
}

TEST(LodSelection, TheComposedVolumeHasTheStoredErrorsOfItsBricks) {
    const Model2Data& m = model2();
    const ContainerReader& r = *m.reader;
    double mean = 0;
    for (std::uint64_t i = 0; i < r.brick_count(); ++i) mean += r.entry(i).lod_errors[2];
    mean /= double(r.brick_count());
    const auto choices = select_lod(r, {mean});
    const Tensor<float> shown = compose_lod(r, choices);
    for (const LodChoice& c : choices) {
        const auto& ranks = r.header().lod_ranks;
        const std::size_t k = std::find(ranks.begin(), ranks.end(), c.rank) - ranks.begin();
        ASSERT_LT(k, ranks.size());
        double sum = 0;
        std::size_t n = 0;
        const std::size_t span = r.octree().inner() << c.brick.level;
        for (std::size_t z = c.brick.position[2] * span; z < std::min<std::size_t>(50, (c.brick.position[2] + 1) * span); ++z)
            for (std::size_t y = c.brick.position[1] * span; y < std::min<std::size_t>(60, (c.brick.position[1] + 1) * span); ++y)
                for (std::size_t x = c.brick.position[0] * span; x < std::min<std::size_t>(70, (c.brick.position[0] + 1) * span); ++x) {
                    const double d = double(shown(x, y, z)) - m.volume(x, y, z);
                    sum += d * d, ++n;
                }
        EXPECT_NEAR(std::sqrt(sum / double(n)), r.entry(c.brick).lod_errors[k], 1e-3 * r.entry(c.brick).lod_errors[k] + 1e-5)
            << "level " << c.brick.level;
    }
}

TEST(LodSelection, BoundariesBetweenLevelsShowNoSeam) {
    // Where a coarse brick meets a finer one, the step across the boundary in the composed volume
    // is no larger than the steps of the original there (plus the approximation error): coarse
    // bricks are interpolated from samples their borders hold, not from their inner voxels only.
    const Model2Data& m = model2();
    const ContainerReader& r = *m.reader;
    double mean = 0;
    for (std::uint64_t i = 0; i < r.brick_count(); ++i) mean += r.entry(i).lod_errors[1];
    mean /= double(r.brick_count());
    const auto choices = select_lod(r, {mean});
    const Tensor<float> shown = compose_lod(r, choices);
    // The level of the chosen brick that holds each voxel.
    Tensor<float> level(shown.shape());
    for (const LodChoice& c : choices) {
        const std::size_t span = r.octree().inner() << c.brick.level;
        for (std::size_t z = c.brick.position[2] * span; z < std::min<std::size_t>(50, (c.brick.position[2] + 1) * span); ++z)
            for (std::size_t y = c.brick.position[1] * span; y < std::min<std::size_t>(60, (c.brick.position[1] + 1) * span); ++y)
                for (std::size_t x = c.brick.position[0] * span; x < std::min<std::size_t>(70, (c.brick.position[0] + 1) * span); ++x)
                    level(x, y, z) = float(c.brick.level);
    }
    // Mean |step| along x of the composed volume over that of the original, at pairs across a
    // level boundary and at pairs inside one brick: a seam makes the first far larger.
    double across[2] = {0, 0}, inside[2] = {0, 0};
    std::size_t pairs = 0;
    for (std::size_t z = 0; z < 50; ++z)
        for (std::size_t y = 0; y < 60; ++y)
            for (std::size_t x = 0; x + 1 < 70; ++x) {
                const double s = std::abs(shown(x + 1, y, z) - shown(x, y, z)), o = std::abs(m.volume(x + 1, y, z) - m.volume(x, y, z));
                double* sum = level(x, y, z) != level(x + 1, y, z) ? across : inside;
                sum[0] += s, sum[1] += o;
                pairs += sum == across;
            }
    ASSERT_GT(pairs, 100u);  // the selection mixes levels along x
    const double ratio_across = across[0] / across[1], ratio_inside = inside[0] / inside[1];
    EXPECT_LT(ratio_across, 1.25 * std::max(1.0, ratio_inside)) << "across " << ratio_across << ", inside " << ratio_inside;
}

// A coded model-1 brick's border is fitted, not the neighbour's samples; composing a level
// interpolates across brick faces into the border, so compose_lod takes the border from the
// chosen neighbours (stitching): level 1 composed is then the trilinear upsampling of the
// extracted level 1, faces included.
TEST(LodSelection, ComposingACodedLevelReadsTheNeighboursAcrossBrickFaces) {
    test::TempDir dir;
    BrickedBuildOptions b;
    b.inner = 12;
    b.border = 2;
    b.step.step = 0.002;
    const auto reader = test::build_container(dir, blobs_volume(Shape{60, 50, 40}, 5), b, "coded.tamr");
    const Octree& octree = reader->octree();
    std::vector<LodChoice> choices;
    for (std::uint64_t node = 0; node < reader->brick_count(); ++node)
        if (octree.brick(node).level == 1) choices.push_back({octree.brick(node), reader->header().rank});
    ASSERT_GT(choices.size(), 8u);
    const Tensor<float> shown = compose_lod(*reader, choices);
    ExtractRequest request;
    request.level = 1;
    const Tensor<float> coarse = extract_region(*reader, request);
    // x at level coordinate (x + 1/2) / 2 - 1/2, clamped to the level (lod_taps).
    const auto tap = [&](std::size_t x, std::size_t n, std::size_t& i0, std::size_t& i1) {
        const double c = (double(x) + 0.5) / 2 - 0.5, f = std::floor(c);
        const auto clamp = [&](double v) { return std::size_t(std::clamp(v, 0.0, double(coarse.dim(n) - 1))); };
        i0 = clamp(f), i1 = clamp(f + 1);
        return c - f;
    };
    double worst = 0, span = 0;
    for (std::size_t z = 0; z < 40; ++z)
        for (std::size_t y = 0; y < 50; ++y)
            for (std::size_t x = 0; x < 60; ++x) {
                std::size_t x0, x1, y0, y1, z0, z1;
                const double wx = tap(x, 0, x0, x1), wy = tap(y, 1, y0, y1), wz = tap(z, 2, z0, z1);
                const auto lx = [&](std::size_t yy, std::size_t zz) { return coarse(x0, yy, zz) + wx * (coarse(x1, yy, zz) - coarse(x0, yy, zz)); };
                const double c0 = lx(y0, z0) + wy * (lx(y1, z0) - lx(y0, z0)), c1 = lx(y0, z1) + wy * (lx(y1, z1) - lx(y0, z1));
                worst = std::max(worst, std::abs(double(shown(x, y, z)) - (c0 + wz * (c1 - c0))));
                span = std::max(span, std::abs(double(shown(x, y, z))));
            }
    // Float rounding only; without the stitching the fitted borders made it 0.088 (span 1.9).
    EXPECT_LT(worst, 1e-5 * span) << "span " << span;
}

TEST(LodSelection, BrickBoxesAreDrawnAndModelOneIsRefused) {
    const Model2Data& m = model2();
    RenderSettings s;
    s.width = s.height = 96;
    Image image{96, 96, std::vector<std::uint8_t>(4 * 96 * 96, 0)};
    draw_brick_boxes(image, *m.reader, select_lod(*m.reader, {0.0}), s);
    EXPECT_GT(image.coverage(), 0.05);
    test::TempDir dir;
    BrickedBuildOptions b;
    b.rank = 4;
    EXPECT_THROW(select_lod(*test::build_container(dir, blobs_volume(Shape{20, 20, 20}, 1), b), {1.0}), InvalidArgument);
}

}  // namespace
}  // namespace tamr
