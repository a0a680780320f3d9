// A target's trial sample (docs/decisions.md, "Trials on a sample of the slabs"): which slabs it
// keeps, and that its slabs and boxes read the source's own slices wherever a read crosses
// from one kept slab to the next.
#include "tamr/volume/slab_sample.hpp"

#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/volume/array_source.hpp"

namespace tamr {
namespace {

using Slabs = std::vector<std::pair<std::size_t, std::size_t>>;

TEST(SlabSample, KeepsEveryStrideThSlabFromTheMiddleOfTheFirstStride) {
    EXPECT_EQ(sampled_slabs(256, 64, 2), (Slabs{{64, 64}, {192, 64}}));
    EXPECT_EQ(sampled_slabs(1285, 64, 8), (Slabs{{256, 64}, {768, 64}, {1280, 5}}));  // the last slab short
    EXPECT_EQ(sampled_slabs(100, 64, 1), (Slabs{{0, 64}, {64, 36}}));                  // stride 1: all of it
    EXPECT_EQ(sampled_slabs(100, 64, 8), (Slabs{{64, 36}}));  // stride/2 past the last: the middle one
    EXPECT_EQ(sampled_slabs(30, 64, 4), (Slabs{{0, 30}}));
    EXPECT_TRUE(sampled_slabs(0, 64, 4).empty());
    EXPECT_THROW(sampled_slabs(100, 0, 2), InvalidArgument);
    EXPECT_THROW(sampled_slabs(100, 8, 0), InvalidArgument);
}

TEST(SlabSample, ReadsTheSourcesSlicesAcrossItsSeams) {
    const Dims3 d{7, 5, 40};
    std::vector<float> samples(d[0] * d[1] * d[2]);
    for (std::size_t i = 0; i < samples.size(); ++i) samples[i] = float(i);
    auto sample = sample_slabs(make_array_source(ArrayView::contiguous(samples.data(), DType::f32, d)), 6, 3);
    // 40 slices make 7 slabs of 6 (the last of 4): 1 in 3 keeps slabs 1 and 4.
    const Slabs kept = sampled_slabs(40, 6, 3);
    ASSERT_EQ(kept, (Slabs{{6, 6}, {24, 6}}));
    EXPECT_EQ(sample->dims(), (Dims3{7, 5, 12}));
    EXPECT_EQ(sample->info().dtype, DType::f32);
    EXPECT_NE(sample->name().find("1 in 3 of its 6-slice slabs"), std::string::npos) << sample->name();
    const std::vector<std::size_t> source_slice = {6, 7, 8, 9, 10, 11, 24, 25, 26, 27, 28, 29};
    const std::size_t slice = d[0] * d[1];
    // A slab across the seam (sample slices 4..8), and every slice read alone.
    std::vector<float> slab(slice * 5);
    sample->read_slab(4, 5, slab);
    for (std::size_t k = 0; k < 5; ++k)
        for (std::size_t i = 0; i < slice; ++i) ASSERT_EQ(slab[k * slice + i], samples[source_slice[4 + k] * slice + i]) << k;
    std::vector<float> one(slice);
    for (std::size_t z = 0; z < 12; ++z) {
        sample->read_slab(z, 1, one);
        EXPECT_EQ(one[3], samples[source_slice[z] * slice + 3]) << z;
    }
    // A box across the seam.
    std::vector<float> box(2 * 3 * 4);
    sample->read_box(Box{{1, 2, 4}, {3, 5, 8}}, box);
    for (std::size_t z = 0; z < 4; ++z)
        for (std::size_t y = 0; y < 3; ++y)
            for (std::size_t x = 0; x < 2; ++x)
                EXPECT_EQ(box[x + 2 * (y + 3 * z)], samples[(1 + x) + d[0] * ((2 + y) + d[1] * source_slice[4 + z])]);
    // Reads outside the sample are refused as any source's.
    EXPECT_THROW(sample->read_slab(10, 3, std::span<float>(slab.data(), slice * 3)), InvalidArgument);
}

}  // namespace
}  // namespace tamr
