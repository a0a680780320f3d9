#include "tamr/hierarchy/octree.hpp"

#include <gtest/gtest.h>

#include <set>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(Octree, LevelsHalveUntilOneBrickHoldsTheRoot) {
    const Octree o(Dims3{256, 256, 108}, 28, 2);
    EXPECT_EQ(o.brick_size(), 32u);
    ASSERT_EQ(o.level_count(), 5u);
    EXPECT_EQ(o.level_dims(1), (Dims3{128, 128, 54}));
    EXPECT_EQ(o.level_dims(4), (Dims3{16, 16, 7}));
    EXPECT_EQ(o.grid(0), (std::array<std::uint32_t, 3>{10, 10, 4}));
    EXPECT_EQ(o.grid(4), (std::array<std::uint32_t, 3>{1, 1, 1}));
    EXPECT_EQ(o.total_bricks(), 400u + 50 + 9 + 4 + 1);
    const Octree single(Dims3{5, 3, 1}, 28, 2);
    EXPECT_EQ(single.level_count(), 1u);
    EXPECT_THROW(Octree(Dims3{0, 3, 3}, 28, 2), InvalidArgument);
}

TEST(Octree, NodeIdsAreABijectionAndParentsContainTheirChildren) {
    const Octree o(Dims3{97, 61, 33}, 28, 2);
    std::set<std::uint64_t> seen;
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        const BrickId b = o.brick(id);
        EXPECT_EQ(o.node_id(b), id);
        seen.insert(id);
        if (b.level + 1 < o.level_count()) {
            const BrickId p = o.parent(b);
            const auto children = o.children(p);
            EXPECT_NE(std::find(children.begin(), children.end(), b), children.end());
            // The parent's inner box covers the child's at half resolution.
            const Box c = o.inner_box(b), pb = o.inner_box(p);
            for (std::size_t n = 0; n < 3; ++n) {
                EXPECT_GE(c.begin[n] / 2, pb.begin[n]);
                EXPECT_LE((c.end[n] + 1) / 2, pb.end[n]);
            }
        }
    }
    EXPECT_EQ(seen.size(), o.total_bricks());
    EXPECT_THROW(o.parent(o.brick(o.total_bricks() - 1)), InvalidArgument);
    EXPECT_THROW(o.brick(o.total_bricks()), InvalidArgument);
}

TEST(Octree, InnerBoxesTileEveryLevelExactly) {
    const Octree o(Dims3{70, 29, 57}, 28, 2);
    for (std::size_t l = 0; l < o.level_count(); ++l) {
        const Dims3& d = o.level_dims(l);
        std::vector<int> covered(d[0] * d[1] * d[2], 0);
        for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
            const BrickId b = o.brick(id);
            if (b.level != l) continue;
            const Box box = o.inner_box(b);
            for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
                for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                    for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) covered[x + d[0] * (y + d[1] * z)]++;
        }
        for (int c : covered) ASSERT_EQ(c, 1) << "level " << l;
    }
}

}  // namespace
}  // namespace tamr
