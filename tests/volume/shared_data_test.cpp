// The real volumes of ../shared/data, read through open_volume and checked against statistics
// computed independently (a Python script over the decompressed NRRD payloads, 2026-12-14).
// Skips when ../shared/data is absent.

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "tamr/volume/open_volume.hpp"

namespace tamr {
namespace {

struct Expected {
    const char* file;
    Dims3 dims;
    DType dtype;
    double min, max, mean, mean_tolerance;
    double voxel_10_20_30;
};

const Expected kVolumes[] = {
    {"cranium_ct_256x256x108_int16.nrrd", {256, 256, 108}, DType::i16, -1024, 2986, -585.955280, 1e-4, -1009},
    {"embryo_256x256x256_uint8.nrrd", {256, 256, 256}, DType::u8, 0, 197, 3.798283, 1e-5, 0},
    {"lidc2_chest_ct_256x256x133_uint8.nrrd", {256, 256, 133}, DType::u8, 0, 255, 7.054514, 1e-5, 0},
    {"vorticity_128x128x41_float32.nrrd", {128, 128, 41}, DType::f32, -0.0002043386484729126, 0.0002281117340316996,
     -8.487352388e-07, 1e-11, -7.496448688470991e-06},
    {"wmag_91x91x91_float32.nrrd", {91, 91, 91}, DType::f32, 0.049705442041158676, 265.2955322265625, 20.443813,
     1e-5, 20.297727584838867},
};

TEST(SharedData, NrrdVolumesHaveTheirIndependentlyComputedStatistics) {
    const std::filesystem::path data = TAMR_SHARED_DATA;
    if (!std::filesystem::exists(data)) GTEST_SKIP() << data << " is absent";
    for (const Expected& e : kVolumes) {
        const auto path = data / e.file;
        if (!std::filesystem::exists(path)) {
            ADD_FAILURE() << path << " is missing from " << data;
            continue;
        }
        auto source = open_volume(path.string());
        EXPECT_EQ(source->info().dims, e.dims) << e.file;
        EXPECT_EQ(source->info().dtype, e.dtype) << e.file;
        // Slab by slab, as every consumer reads.
        double sum = 0, lo = 1e300, hi = -1e300;
        const std::size_t depth = 7;
        std::vector<float> slab(source->info().slice_voxels() * depth);
        for (std::size_t z = 0; z < e.dims[2]; z += depth) {
            const std::size_t d = std::min(depth, e.dims[2] - z);
            source->read_slab(z, d, slab);
            for (std::size_t i = 0; i < source->info().slice_voxels() * d; ++i) {
                sum += slab[i];
                lo = std::min(lo, double(slab[i]));
                hi = std::max(hi, double(slab[i]));
            }
        }
        EXPECT_EQ(lo, static_cast<float>(e.min)) << e.file;
        EXPECT_EQ(hi, static_cast<float>(e.max)) << e.file;
        EXPECT_NEAR(sum / double(source->info().voxels()), e.mean, e.mean_tolerance) << e.file;
        std::vector<float> one(1);
        source->read_box(Box{{10, 20, 30}, {11, 21, 31}}, one);
        EXPECT_EQ(one[0], static_cast<float>(e.voxel_10_20_30)) << e.file;
    }
}

TEST(SharedData, CraniumSpacingComesFromTheHeader) {
    const std::filesystem::path path = std::filesystem::path(TAMR_SHARED_DATA) / "cranium_ct_256x256x108_int16.nrrd";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is absent";
    const auto info = open_volume(path.string())->info();
    EXPECT_DOUBLE_EQ(info.spacing[0], 0.957);
    EXPECT_DOUBLE_EQ(info.spacing[2], 1.5);
}

// Run by CTest after scripts/fetch_cranium.sh (TAMR_FETCHED_CRANIUM names its output).
TEST(FetchedCranium, EqualsTheSharedCopyVoxelForVoxel) {
    const char* fetched = std::getenv("TAMR_FETCHED_CRANIUM");
    if (!fetched || !std::filesystem::exists(fetched)) GTEST_SKIP() << "the fetched Cranium CT is absent";
    const std::filesystem::path shared = std::filesystem::path(TAMR_SHARED_DATA) / "cranium_ct_256x256x108_int16.nrrd";
    auto a = open_volume(fetched);
    EXPECT_EQ(a->info().dims, (Dims3{256, 256, 108}));
    EXPECT_EQ(a->info().dtype, DType::i16);
    EXPECT_NEAR(a->info().spacing[0], 0.957, 1e-3);
    EXPECT_EQ(a->info().spacing[2], 1.5);
    const Tensor<float> va = a->read_all();
    const ValueRange r = a->value_range();
    EXPECT_EQ(r.min, -1024);
    EXPECT_EQ(r.max, 2986);
    if (!std::filesystem::exists(shared)) GTEST_SKIP() << shared << " is absent";
    const Tensor<float> vb = open_volume(shared.string())->read_all();
    EXPECT_EQ(std::memcmp(va.data(), vb.data(), va.numel() * sizeof(float)), 0);
}

}  // namespace
}  // namespace tamr
