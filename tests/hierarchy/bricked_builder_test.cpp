#include "tamr/hierarchy/bricked_builder.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "support/planted.hpp"
#include "support/temp_dir.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

// Odd dims, three levels; a raw file so the build goes through a real VolumeSource.
struct Built {
    test::TempDir dir;
    Tensor<float> volume;
    std::shared_ptr<const ContainerReader> reader;
    BuildReport report;

    Built(const char* quant, std::size_t rank, const Dims3& dims = {70, 45, 61}) {
        volume = blobs_volume(Shape{dims[0], dims[1], dims[2]}, 11);
        write_raw(dir / "v.raw", volume.view(), DType::f32);
        OpenOptions o;
        o.dims = dims;
        o.dtype = DType::f32;
        auto source = open_volume((dir / "v.raw").string(), o);
        BrickedBuildOptions options;
        options.rank = rank;
        options.quantization = parse_quantization_scheme(quant);
        ContainerHeader h;
        h.dims = dims;
        h.rank = static_cast<std::uint32_t>(rank);
        h.quantization = options.quantization;
        ContainerWriter writer(dir / "v.tamr", h);
        report = build_bricked(*source, writer, options);
        writer.finish();
        reader = ContainerReader::open(dir / "v.tamr");
    }
};

TEST(BrickedBuilder, FullRankFloatLevelZeroReproducesTheVolume) {
    // Rank 32 of a 32^3 brick is exact; only float rounding remains.
    Built b("U:32 B:32", 32);
    const Tensor<float> level0 = extract_region(*b.reader, ExtractRequest{});
    EXPECT_LT(test::max_abs_difference<float>(level0.view(), b.volume.view()), 1e-4);
    EXPECT_EQ(b.report.bricks_per_level.size(), b.reader->octree().level_count());
    const ValueRange r = value_range<float>(b.volume.view());
    EXPECT_EQ(b.reader->header().range.min, r.min);
    EXPECT_EQ(b.reader->header().range.max, r.max);
}

TEST(BrickedBuilder, LevelZeroAtFullRankEqualsThePerBrickReferenceReconstruction) {
    Built b("U:16lin B:8logs+", 16);
    const Tensor<float> level0 = extract_region(*b.reader, ExtractRequest{});
    // Reference: decode every level-0 brick on its own and place its inner part.
    const Octree& o = b.reader->octree();
    for (std::uint64_t id = 0; id < o.brick_count(0); ++id) {
        const BrickId brick = o.brick(id);
        const Tensor<float> decoded = decode_brick(*b.reader, id, 0);
        const Box box = o.inner_box(brick);
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x)
                    // The same decode, but extraction runs it on the pool where the per-brick
                    // call may split its products across threads: equal up to float rounding.
                    ASSERT_NEAR(level0(x, y, z), decoded(x - box.begin[0] + 2, y - box.begin[1] + 2, z - box.begin[2] + 2),
                                1e-5f);
    }
    // And it approximates the volume (rank 16 of smooth blobs, 8-bit log core).
    EXPECT_GT(compare(b.volume.view(), level0.view()).psnr_db(), 35.0);
}

TEST(BrickedBuilder, ARegionEqualsTheSameCropOfTheFullExtraction) {
    Built b("U:16lin B:8log+", 16);
    const Tensor<float> full = extract_region(*b.reader, ExtractRequest{});
    ExtractRequest r;
    r.box = Box{{13, 27, 29}, {69, 44, 58}};
    const Tensor<float> part = extract_region(*b.reader, r);
    const std::size_t begin[] = {13, 27, 29}, extent[] = {56, 17, 29};
    const Tensor<float> crop = Tensor<float>::from(full.view().sub_box(begin, extent));
    EXPECT_EQ(test::max_abs_difference<float>(part.view(), crop.view()), 0.0);
    // Through a cache: the same voxels, and a second extraction only hits.
    DecodedBrickCache cache(std::uint64_t{64} << 20);
    const Tensor<float> cached = extract_region(*b.reader, r, &cache);
    EXPECT_EQ(test::max_abs_difference<float>(cached.view(), crop.view()), 0.0);
    const auto misses = cache.counters().misses;
    extract_region(*b.reader, r, &cache);
    EXPECT_EQ(cache.counters().misses, misses);
    EXPECT_GT(cache.counters().hits, 0u);
    r.rank = 4;
    const Tensor<float> low = extract_region(*b.reader, r);
    EXPECT_GT(test::max_abs_difference<float>(low.view(), crop.view()), 0.0);
    r.box = Box{{0, 0, 0}, {71, 1, 1}};
    EXPECT_THROW(extract_region(*b.reader, r), InvalidArgument);
}

TEST(BrickedBuilder, CoarserLevelsAreTheAveragedFinerReconstructionWithinQuantization) {
    Built b("U:32 B:32", 32);
    const Tensor<float> level0 = extract_region(*b.reader, ExtractRequest{});
    ExtractRequest one;
    one.level = 1;
    const Tensor<float> level1 = extract_region(*b.reader, one);
    ASSERT_EQ(level1.shape(), (Shape{35, 23, 31}));
    // 2x2x2 means of level 0 (odd edges: the voxels that exist).
    double worst = 0;
    for (std::size_t z = 0; z < 31; ++z)
        for (std::size_t y = 0; y < 23; ++y)
            for (std::size_t x = 0; x < 35; ++x) {
                double sum = 0;
                int n = 0;
                for (std::size_t dz = 0; dz < 2; ++dz)
                    for (std::size_t dy = 0; dy < 2; ++dy)
                        for (std::size_t dx = 0; dx < 2; ++dx)
                            if (2 * x + dx < 70 && 2 * y + dy < 45 && 2 * z + dz < 61) sum += level0(2 * x + dx, 2 * y + dy, 2 * z + dz), ++n;
                worst = std::max(worst, std::abs(sum / n - level1(x, y, z)));
            }
    EXPECT_LT(worst, 1e-4);
}

TEST(BrickedBuilder, ConstantRegionsBecomeConstantBricks) {
    test::TempDir dir;
    Tensor<float> v(Shape{60, 30, 30});
    v.fill(3.f);
    for (std::size_t z = 0; z < 30; ++z)
        for (std::size_t y = 0; y < 30; ++y)
            for (std::size_t x = 0; x < 20; ++x) v(x, y, z) = float(x + y + z);
    write_raw(dir / "c.raw", v.view(), DType::f32);
    OpenOptions o;
    o.dims = Dims3{60, 30, 30};
    o.dtype = DType::f32;
    auto source = open_volume((dir / "c.raw").string(), o);
    ContainerHeader h;
    h.dims = {60, 30, 30};
    ContainerWriter writer(dir / "c.tamr", h);
    const BuildReport report = build_bricked(*source, writer, {});
    writer.finish();
    EXPECT_GE(report.constant_per_level[0], 1u);
    const auto reader = ContainerReader::open(dir / "c.tamr");
    const Tensor<float> back = extract_region(*reader, ExtractRequest{});
    EXPECT_EQ(back(59, 29, 29), 3.f);
}

}  // namespace
}  // namespace tamr
