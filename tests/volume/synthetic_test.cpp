#include "tamr/volume/synthetic.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <cstring>
#include <functional>
#include <numbers>
#include <string>
#include <vector>

#include "tamr/core/thread_pool.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

using Direction = std::array<double, 3>;
using MakeSource = std::function<std::unique_ptr<VolumeSource>(const Dims3&)>;

// A small configuration of the procedural generator that shows all its levels in 64^3.
ProceduralParameters small_procedural(std::uint64_t seed = 1) {
    ProceduralParameters p;
    p.finest_cell = 4;
    p.levels = 3;
    p.empty_region = 16;
    p.seed = seed;
    return p;
}

struct Generator {
    std::string name;
    MakeSource make;
};

std::vector<Generator> generators() {
    return {
        {"marschner-lobb", [](const Dims3& d) { return make_marschner_lobb_source(d); }},
        {"dental", [](const Dims3& d) { return make_dental_source(d); }},
        {"procedural", [](const Dims3& d) { return make_procedural_source(d, small_procedural()); }},
        {"procedural defaults", [](const Dims3& d) { return make_procedural_source(d); }},
    };
}

bool same_bits(const float* a, const float* b, std::size_t count) {
    return std::memcmp(a, b, count * sizeof(float)) == 0;
}

// The volume read in slabs of `depth` slices (the last one shorter).
std::vector<float> read_in_slabs(VolumeSource& source, std::size_t depth) {
    const Dims3 dims = source.dims();
    std::vector<float> all(source.info().voxels());
    const std::size_t slice = dims[0] * dims[1];
    for (std::size_t z = 0; z < dims[2]; z += depth) {
        const std::size_t d = std::min(depth, dims[2] - z);
        source.read_slab(z, d, std::span(all.data() + slice * z, slice * d));
    }
    return all;
}

// The mean of `volume` over planes perpendicular to the unit `direction`, in bins one voxel
// thick; only the bins holding at least a quarter of the largest bin's voxels (the ends of the
// profile cut few voxels and are noisy).
std::vector<double> plane_profile(const Tensor<float>& volume, const Direction& direction) {
    const double cx = 0.5 * static_cast<double>(volume.dim(0) - 1), cy = 0.5 * static_cast<double>(volume.dim(1) - 1),
                 cz = 0.5 * static_cast<double>(volume.dim(2) - 1);
    const double reach = std::abs(direction[0]) * cx + std::abs(direction[1]) * cy + std::abs(direction[2]) * cz;
    const std::size_t bins = static_cast<std::size_t>(2 * reach) + 2;
    std::vector<double> sum(bins, 0.0), count(bins, 0.0);
    for (std::size_t z = 0; z < volume.dim(2); ++z)
        for (std::size_t y = 0; y < volume.dim(1); ++y)
            for (std::size_t x = 0; x < volume.dim(0); ++x) {
                const double t = (static_cast<double>(x) - cx) * direction[0] +
                                 (static_cast<double>(y) - cy) * direction[1] +
                                 (static_cast<double>(z) - cz) * direction[2];
                const auto bin = static_cast<std::size_t>(t + reach + 0.5);
                sum[bin] += volume(x, y, z);
                count[bin] += 1;
            }
    const double most = *std::max_element(count.begin(), count.end());
    std::vector<double> profile;
    for (std::size_t i = 0; i < bins; ++i)
        if (count[i] >= 0.25 * most) profile.push_back(sum[i] / count[i]);
    return profile;
}

// The period (in samples) within [shortest, longest] at which the discrete-time Fourier
// transform of the profile (mean removed, Hann window) peaks, scanned in fine frequency steps.
double dominant_period(const std::vector<double>& profile, double shortest, double longest) {
    const std::size_t n = profile.size();
    double mean = 0;
    for (double v : profile) mean += v;
    mean /= static_cast<double>(n);
    std::vector<double> windowed(n);
    for (std::size_t i = 0; i < n; ++i)
        windowed[i] =
            (profile[i] - mean) *
            (0.5 - 0.5 * std::cos(2 * std::numbers::pi * static_cast<double>(i) / static_cast<double>(n - 1)));
    double best_power = -1, best_period = 0;
    for (double frequency = 1 / longest; frequency <= 1 / shortest; frequency += 0.0005) {
        std::complex<double> sum = 0;
        for (std::size_t i = 0; i < n; ++i)
            sum += windowed[i] * std::polar(1.0, -2 * std::numbers::pi * frequency * static_cast<double>(i));
        if (std::norm(sum) > best_power) {
            best_power = std::norm(sum);
            best_period = 1 / frequency;
        }
    }
    return best_period;
}

double mean_of(const Tensor<float>& v) {
    double sum = 0;
    for (std::size_t i = 0; i < v.numel(); ++i) sum += v.data()[i];
    return sum / static_cast<double>(v.numel());
}

// Sizes of the 6-connected components of the voxels that differ from 0.
std::vector<std::size_t> component_sizes(const Tensor<float>& v) {
    const std::size_t nx = v.dim(0), ny = v.dim(1), nz = v.dim(2), count = v.numel();
    std::vector<char> seen(count, 0);
    std::vector<std::size_t> sizes, stack;
    for (std::size_t start = 0; start < count; ++start) {
        if (seen[start] || v.data()[start] == 0) continue;
        std::size_t size = 0;
        seen[start] = 1;
        stack.push_back(start);
        while (!stack.empty()) {
            const std::size_t i = stack.back();
            stack.pop_back();
            ++size;
            const std::size_t x = i % nx, y = (i / nx) % ny, z = i / (nx * ny);
            const auto visit = [&](bool inside, std::size_t j) {
                if (inside && !seen[j] && v.data()[j] != 0) {
                    seen[j] = 1;
                    stack.push_back(j);
                }
            };
            visit(x > 0, i - 1);
            visit(x + 1 < nx, i + 1);
            visit(y > 0, i - nx);
            visit(y + 1 < ny, i + nx);
            visit(z > 0, i - nx * ny);
            visit(z + 1 < nz, i + nx * ny);
        }
        sizes.push_back(size);
    }
    return sizes;
}

TEST(Synthetic, MarschnerLobbMatchesTheAnalyticFormulaAndRange) {
    const Tensor<float> v = marschner_lobb(Shape{21, 21, 21});
    const ValueRange range = value_range<float>(v.view());
    EXPECT_GE(range.min, 0.0);
    EXPECT_LE(range.max, 1.0);
    // At the centre (0,0,0): rho = cos(2 pi 6 cos 0) = 1, value = (1 + 0.25 * 2) / 2.5 = 0.6.
    EXPECT_NEAR(v(10, 10, 10), 0.6, 1e-6);
    // At z = 1 the sine term is 1: (0.25 (1 + rho)) / 2.5 with r = 0 gives 0.2.
    EXPECT_NEAR(v(10, 10, 20), 0.2, 1e-6);
    // At z = -1 and r = 0 the signal takes its maximum (1 + 1 + 0.5) / 2.5 = 1.
    EXPECT_NEAR(v(10, 10, 0), 1.0, 1e-6);
    // At (x, y) = (1, 0), r = 1: cos(pi / 2) = 0, so rho = 1 again; z = 0.5 gives
    // (1 - sin(pi / 4) + 0.5) / 2.5.
    EXPECT_NEAR(v(20, 10, 15), (1.5 - std::sin(std::numbers::pi / 4)) / 2.5, 1e-6);
    // At r = 0.5 (x = 0.5, y = 0), z = 0: rho = cos(12 pi cos(pi / 4)).
    const double rho = std::cos(12 * std::numbers::pi * std::cos(std::numbers::pi / 4));
    EXPECT_NEAR(v(15, 10, 10), (1 + 0.25 * (1 + rho)) / 2.5, 1e-6);
    EXPECT_THROW(marschner_lobb(Shape{4, 4}), InvalidArgument);
}

TEST(Synthetic, MarschnerLobbSourceGivesTheTensorsSamplesAndStatesItsInfo) {
    const auto source = make_marschner_lobb_source({21, 17, 9});
    const Tensor<float> expected = marschner_lobb(Shape{21, 17, 9});
    const Tensor<float> read = source->read_all();
    EXPECT_TRUE(same_bits(read.data(), expected.data(), read.numel()));
    const VolumeInfo& info = source->info();
    EXPECT_EQ(info.dims, (Dims3{21, 17, 9}));
    EXPECT_EQ(info.dtype, DType::f32);
    EXPECT_EQ(info.format, "synthetic");
    EXPECT_EQ(info.spacing, (std::array<double, 3>{1, 1, 1}));
    ASSERT_TRUE(info.range.has_value());
    EXPECT_EQ(info.range->min, 0.0);
    EXPECT_EQ(info.range->max, 1.0);
    EXPECT_EQ(source->name(), "marschner-lobb 21x17x9");
    EXPECT_EQ(make_dental_source({8, 8, 8})->name(), "dental 8x8x8");
    EXPECT_EQ(make_procedural_source({8, 8, 8})->info().format, "synthetic");
}

TEST(Synthetic, BlobsAreDeterministicForASeedAndDifferAcrossSeeds) {
    const Tensor<float> a = blobs_volume(Shape{16, 12, 10}, 3), b = blobs_volume(Shape{16, 12, 10}, 3),
                        c = blobs_volume(Shape{16, 12, 10}, 4);
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.numel() * sizeof(float)), 0);
    EXPECT_NE(std::memcmp(a.data(), c.data(), a.numel() * sizeof(float)), 0);
    EXPECT_THROW(blobs_volume(Shape{4, 4}), InvalidArgument);
}

TEST(Synthetic, SeededSourcesRepeatForASeedAndDifferAcrossSeeds) {
    const Dims3 dims{40, 32, 24};
    DentalParameters dental;
    const Tensor<float> d1 = make_dental_source(dims, dental)->read_all(),
                        d2 = make_dental_source(dims, dental)->read_all();
    dental.seed = 2;
    const Tensor<float> d3 = make_dental_source(dims, dental)->read_all();
    EXPECT_TRUE(same_bits(d1.data(), d2.data(), d1.numel()));
    EXPECT_FALSE(same_bits(d1.data(), d3.data(), d1.numel()));

    const Tensor<float> p1 = make_procedural_source(dims, small_procedural(1))->read_all(),
                        p2 = make_procedural_source(dims, small_procedural(1))->read_all(),
                        p3 = make_procedural_source(dims, small_procedural(2))->read_all();
    EXPECT_TRUE(same_bits(p1.data(), p2.data(), p1.numel()));
    EXPECT_FALSE(same_bits(p1.data(), p3.data(), p1.numel()));
}

TEST(Synthetic, EverySourceReadsTheSameBitsWhateverTheSlabPartition) {
    const Dims3 dims{37, 45, 23};  // odd sizes: partial bands of rows and partial slabs
    for (const Generator& generator : generators()) {
        SCOPED_TRACE(generator.name);
        const auto source = generator.make(dims);
        const Tensor<float> whole = source->read_all();
        for (std::size_t depth : {1, 7}) {
            const std::vector<float> slabs = read_in_slabs(*source, depth);
            EXPECT_TRUE(same_bits(whole.data(), slabs.data(), whole.numel())) << "slabs of depth " << depth;
        }
        // A box reads the same samples as the whole volume holds there.
        const Box box{{3, 5, 4}, {30, 41, 19}};
        std::vector<float> cropped(box.voxels());
        source->read_box(box, cropped);
        std::size_t i = 0, mismatches = 0;
        for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
            for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
                for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) mismatches += cropped[i++] != whole(x, y, z);
        EXPECT_EQ(mismatches, 0u);
    }
}

TEST(Synthetic, EverySourceReadsTheSameBitsWhateverTheThreadCount) {
    const Dims3 dims{33, 40, 12};
    for (const Generator& generator : generators()) {
        SCOPED_TRACE(generator.name);
        const auto source = generator.make(dims);
        const Tensor<float> parallel = source->read_all();
        // Inside a parallel region the default pool runs every task on the calling thread.
        Tensor<float> sequential;
        ThreadPool one_thread(1);
        one_thread.parallel_for(1, [&](std::size_t) { sequential = source->read_all(); });
        EXPECT_TRUE(same_bits(parallel.data(), sequential.data(), parallel.numel()));
    }
}

TEST(Synthetic, GeneratedVolumesAreCropsOfLargerOnesAndNeedNoStorage) {
    // A volume of 2^40 voxels (4 TiB of floats) is as cheap to open and sample as a small one,
    // and its corner holds the small volume's samples.
    const Dims3 small{24, 20, 16}, huge{1 << 14, 1 << 13, 1 << 13};
    const std::vector<std::pair<std::string, MakeSource>> seeded = {
        {"dental", [](const Dims3& d) { return make_dental_source(d); }},
        {"procedural", [](const Dims3& d) { return make_procedural_source(d, small_procedural()); }},
    };
    for (const auto& [name, make] : seeded) {
        SCOPED_TRACE(name);
        const Tensor<float> expected = make(small)->read_all();
        const auto large = make(huge);
        EXPECT_EQ(large->info().voxels(), std::uint64_t{1} << 40);
        std::vector<float> corner(expected.numel());
        large->read_box(Box{{0, 0, 0}, small}, corner);
        EXPECT_TRUE(same_bits(expected.data(), corner.data(), corner.size()));
    }
}

TEST(Synthetic, DentalStatisticsStayInTheDocumentedInterval) {
    const auto source = make_dental_source({64, 64, 64});
    const Tensor<float> v = source->read_all();
    const ValueRange range = value_range<float>(v.view());
    // The stated range bounds the samples: 0 (the clamp) to 0.65 + 0.04 + 0.08 + 2 sqrt(3) 0.03.
    ASSERT_TRUE(source->info().range.has_value());
    EXPECT_EQ(source->info().range->min, 0.0);
    EXPECT_NEAR(source->info().range->max, 0.77 + 2 * std::numbers::sqrt3 * 0.03, 1e-5);
    EXPECT_GE(range.min, source->info().range->min);
    EXPECT_LE(range.max, source->info().range->max);
    // docs/synthetic.md: mean about 0.55 with the defaults, samples spread over most of [0, 1].
    EXPECT_NEAR(mean_of(v), 0.55, 0.03);
    EXPECT_LT(range.min, 0.2);
    EXPECT_GT(range.max, 0.8);
}

TEST(Synthetic, DentalPrismsAndRetziusLayersAreTiltedAgainstTheAxes) {
    const DentalParameters p;
    const DentalAxes axes = dental_axes(p);
    for (std::size_t n = 0; n < 3; ++n) {
        EXPECT_LT(std::abs(axes.prism[n]), 0.95) << "prism axis aligned with axis " << n;
        EXPECT_LT(std::abs(axes.retzius_normal[n]), 0.95) << "Retzius normal aligned with axis " << n;
    }
    const double cosine = axes.prism[0] * axes.retzius_normal[0] + axes.prism[1] * axes.retzius_normal[1] +
                          axes.prism[2] * axes.retzius_normal[2];
    EXPECT_NEAR(std::acos(cosine) * 180 / std::numbers::pi, p.retzius_angle_deg, 1e-9);
}

TEST(Synthetic, DentalDailyIncrementsAndRetziusLayersRepeatAtTheirConfiguredPeriods) {
    // The profile along the prism axis shows the daily cross-striations, the profile along the
    // Retzius normal the Retzius layers (planes of other orientations average out).
    struct Periods {
        double daily, retzius;
    };
    for (const Periods periods : {Periods{4.0, 28.0}, Periods{5.0, 40.0}}) {
        DentalParameters p;
        p.daily_period = periods.daily;
        p.retzius_period = periods.retzius;
        SCOPED_TRACE("daily " + std::to_string(p.daily_period) + ", Retzius " + std::to_string(p.retzius_period));
        const Tensor<float> v = make_dental_source({80, 80, 80}, p)->read_all();
        const DentalAxes axes = dental_axes(p);
        const std::vector<double> along_prisms = plane_profile(v, axes.prism);
        const std::vector<double> across_layers = plane_profile(v, axes.retzius_normal);
        EXPECT_NEAR(dominant_period(along_prisms, 2.5, 0.5 * static_cast<double>(along_prisms.size())), p.daily_period,
                    0.1 * p.daily_period);
        EXPECT_NEAR(dominant_period(across_layers, 2.5, 0.5 * static_cast<double>(across_layers.size())),
                    p.retzius_period, 0.1 * p.retzius_period);
    }
}

TEST(Synthetic, ProceduralBackgroundFractionStaysInTheDocumentedBand) {
    // docs/synthetic.md: with the defaults 70 to 90% of the voxels are exactly 0.
    const auto source = make_procedural_source({128, 128, 128});
    const Tensor<float> v = source->read_all();
    std::size_t background = 0;
    for (std::size_t i = 0; i < v.numel(); ++i) background += v.data()[i] == 0.0f;
    const double fraction = static_cast<double>(background) / static_cast<double>(v.numel());
    EXPECT_GE(fraction, 0.70);
    EXPECT_LE(fraction, 0.90);
    const ValueRange range = value_range<float>(v.view());
    EXPECT_EQ(range.min, 0.0);
    EXPECT_LE(range.max, 1.0);
    EXPECT_GT(range.max, 0.5);
}

TEST(Synthetic, ProceduralEmptyRegionsHoldOnlyBackground) {
    // With one level of fine cells, every feature avoids the empty regions entirely: each
    // region is either all 0 or holds structure, and some regions of each kind exist.
    ProceduralParameters p = small_procedural();
    p.levels = 2;  // cells of 4 and 16 voxels, both within the 16-voxel regions
    const Tensor<float> v = make_procedural_source({64, 64, 64}, p)->read_all();
    std::size_t empty = 0, filled = 0;
    for (std::size_t rz = 0; rz < 4; ++rz)
        for (std::size_t ry = 0; ry < 4; ++ry)
            for (std::size_t rx = 0; rx < 4; ++rx) {
                bool any = false;
                for (std::size_t z = 16 * rz; z < 16 * rz + 16; ++z)
                    for (std::size_t y = 16 * ry; y < 16 * ry + 16; ++y)
                        for (std::size_t x = 16 * rx; x < 16 * rx + 16; ++x) any = any || v(x, y, z) != 0;
                (any ? filled : empty) += 1;
            }
    EXPECT_GE(empty, 4u);  // 25% of 64 regions expected
    EXPECT_GE(filled, 32u);
}

TEST(Synthetic, ProceduralFeaturesSpanSeveralScales) {
    // Cells of 4, 16 and 64 voxels: separate structures from a few voxels to tens of thousands.
    const Tensor<float> v = make_procedural_source({96, 96, 96}, small_procedural())->read_all();
    const std::vector<std::size_t> sizes = component_sizes(v);
    const auto count_between = [&](std::size_t lo, std::size_t hi) {
        return std::count_if(sizes.begin(), sizes.end(), [&](std::size_t s) { return s >= lo && s < hi; });
    };
    EXPECT_GE(count_between(1, 64), 100);        // finest blobs, shells and fibres
    EXPECT_GE(count_between(64, 4096), 20);      // the middle level
    EXPECT_GE(count_between(4096, 1 << 30), 2);  // the coarsest level and merged structures
}

TEST(Synthetic, InvalidParametersAreRejectedNamingTheParameter) {
    const auto message_of = [](const std::function<void()>& call) {
        try {
            call();
        } catch (const InvalidArgument& error) {
            return std::string(error.what());
        }
        return std::string("no InvalidArgument");
    };
    DentalParameters dental;
    dental.daily_period = 0;
    EXPECT_NE(message_of([&] { make_dental_source({8, 8, 8}, dental); }).find("daily_period"), std::string::npos);
    dental = {};
    dental.retzius_angle_deg = 90;
    EXPECT_NE(message_of([&] { make_dental_source({8, 8, 8}, dental); }).find("retzius_angle_deg"), std::string::npos);
    ProceduralParameters procedural;
    procedural.finest_cell = 2;
    EXPECT_NE(message_of([&] {
                  make_procedural_source({8, 8, 8}, procedural);
              }).find("finest_cell"),
              std::string::npos);
    procedural = {};
    procedural.empty_fraction = 1.5;
    EXPECT_NE(message_of([&] {
                  make_procedural_source({8, 8, 8}, procedural);
              }).find("empty_fraction"),
              std::string::npos);
    EXPECT_THROW(make_marschner_lobb_source({8, 0, 8}), InvalidArgument);
    EXPECT_THROW(make_dental_source({0, 8, 8}), InvalidArgument);
    EXPECT_THROW(make_procedural_source({8, 8, 0}), InvalidArgument);
}

}  // namespace
}  // namespace tamr
