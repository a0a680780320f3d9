// Distributed and tiled model-2 builds (issue 18). Distributed: N ranks of one local group (threads, the collectives
// of core/communicator) build one container. A group of one equals the single-process build
// byte for byte; a given N gives the same bytes every time; other N differ only by the order
// in which the global HOOI and the LOD sums add their terms (docs/decisions.md, "Distributed
// model 2"), which the voxels bound here. tests/apps/mpi_test.sh runs the same under mpirun.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <string>

#include "support/noisy_ct.hpp"
#include "support/row_recorder.hpp"
#include "support/temp_dir.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/store/distributed_writer.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

// Dims that no brick edge divides; four levels at inner 16 (six rows at level 0).
const char* const kVolume = "synthetic:procedural:61,45,95";

GlobalBuildOptions fixed_rank() {
    GlobalBuildOptions o;
    o.inner = 16;
    o.border = 3;
    o.rank = 8;
    o.lod_ranks = {4, 8};
    return o;
}

GlobalBuildOptions coded() {
    GlobalBuildOptions o = fixed_rank();
    o.border = 2;
    o.rank = 20;
    o.lod_ranks = {8, 20};
    o.step.step = 0.004;
    return o;
}

// The error-bounded mode: residuals on level 0, the coarser levels at the capped step.
GlobalBuildOptions bounded() {
    GlobalBuildOptions o = coded();
    o.step.step = 0.02;
    o.max_error = 0.002;
    o.coarse_step_cap = 0.008;
    return o;
}

BuildReport build_single(const std::filesystem::path& out, const GlobalBuildOptions& options) {
    auto source = open_volume(kVolume);
    ContainerWriter writer(out, container_header(source->info(), options));
    BuildReport r = build_global(*source, writer, options);
    writer.finish();
    return r;
}

// Every rank opens its own source, as ranks of an MPI job do.
std::vector<BuildReport> build_distributed(int ranks, const std::filesystem::path& out, const GlobalBuildOptions& options,
                                           const char* volume = kVolume) {
    std::vector<BuildReport> reports(static_cast<std::size_t>(ranks));
    run_local_group(ranks, [&](Communicator& comm) {
        auto source = open_volume(volume);
        const ContainerHeader header = container_header(source->info(), options);
        DistributedContainerWriter writer(out, header, comm, global_row_order(header.octree()));
        GlobalBuildOptions mine = options;
        mine.communicator = &comm;
        reports[std::size_t(comm.rank())] = build_global(*source, writer, mine);
        writer.finish();
    });
    return reports;
}

// The largest and the RMS difference between two containers' voxels over every level,
// relative to the volume's range.
std::pair<double, double> voxel_differences(const std::filesystem::path& a, const std::filesystem::path& b) {
    const auto ra = ContainerReader::open(a), rb = ContainerReader::open(b);
    const double range = ra->header().range.max - ra->header().range.min;
    double worst = 0, squares = 0, count = 0;
    for (std::size_t level = 0; level < ra->header().octree().level_count(); ++level) {
        ExtractRequest request;
        request.level = level;
        const Tensor<float> va = extract_region(*ra, request), vb = extract_region(*rb, request);
        EXPECT_EQ(va.shape(), vb.shape());
        for (std::size_t i = 0; i < va.numel(); ++i) {
            const double e = std::abs(double(va.data()[i]) - vb.data()[i]) / range;
            worst = std::max(worst, e);
            squares += e * e;
        }
        count += double(va.numel());
    }
    return {worst, std::sqrt(squares / count)};
}

// The bound across N (and tiles) of docs/decisions.md, "Distributed model 2": `built`'s voxels
// against `reference`'s, printed with `label`.
void expect_within_round_off(const std::filesystem::path& reference, const std::filesystem::path& built, const std::string& label,
                             const GlobalBuildOptions& options) {
    const auto [worst, rms] = voxel_differences(reference, built);
    std::printf("%s, %s: voxels differ by at most %.3g of the range, %.3g RMS\n", label.c_str(),
                options.step.step > 0 ? "coded" : "fixed rank", worst, rms);
    EXPECT_LT(worst, 5e-3) << label;
    EXPECT_LT(rms, 1e-4) << label;
}

TEST(DistributedGlobalBuild, AGroupOfOneEqualsTheSingleProcessContainerByteForByte) {
    for (const GlobalBuildOptions& options : {fixed_rank(), coded()}) {
        test::TempDir dir;
        const BuildReport single = build_single(dir / "one.tamr", options);
        const auto reports = build_distributed(1, dir / "group.tamr", options);
        EXPECT_EQ(test::read_bytes(dir / "group.tamr"), test::read_bytes(dir / "one.tamr"));
        EXPECT_EQ(reports[0].level0_squared_error, single.level0_squared_error);
        EXPECT_EQ(reports[0].fits, single.fits);
        EXPECT_EQ(test::list_dir(dir.path()).size(), 2u);
    }
}

class DistributedGlobal : public ::testing::TestWithParam<int> {};

// The bound across N (docs/decisions.md, "Distributed model 2"): the sums differ in their last
// bits, which moves a few core coefficients across a quantization boundary (one 8-bit log code,
// or one step of the coded mode): measured at most 1.1e-3 of the range in a voxel, 5e-5 RMS.
TEST_P(DistributedGlobal, IsReproducibleForItsSizeAndWithinRoundOffOfOneProcess) {
    const int ranks = GetParam();
    for (const GlobalBuildOptions& options : {fixed_rank(), coded()}) {
        test::TempDir dir;
        const BuildReport single = build_single(dir / "one.tamr", options);
        const auto first = build_distributed(ranks, dir / "a.tamr", options);
        build_distributed(ranks, dir / "b.tamr", options);
        EXPECT_EQ(test::read_bytes(dir / "a.tamr"), test::read_bytes(dir / "b.tamr")) << ranks << " ranks, twice";
        expect_within_round_off(dir / "one.tamr", dir / "a.tamr", std::to_string(ranks) + " ranks", options);
        for (const BuildReport& r : first) {
            // Every rank reports the whole build.
            EXPECT_EQ(r.range.min, single.range.min);
            EXPECT_EQ(r.range.max, single.range.max);
            EXPECT_EQ(r.bricks_per_level, single.bricks_per_level);
            EXPECT_NEAR(r.level0_squared_error, single.level0_squared_error, 1e-3 * single.level0_squared_error);
            ASSERT_EQ(r.fits.size(), single.fits.size());
            for (std::size_t i = 0; i < r.fits.size(); ++i) EXPECT_NEAR(r.fits[i], single.fits[i], 1e-7);
            EXPECT_EQ(r.payload_bytes, first[0].payload_bytes);
        }
        EXPECT_EQ(test::list_dir(dir.path()).size(), 3u);
    }
}

// More ranks than level-0 rows (6) at 7: some ranks build nothing at some levels.
INSTANTIATE_TEST_SUITE_P(Ranks, DistributedGlobal, ::testing::Values(2, 3, 7));

// Mixed bounds on 8-bit samples (a body of blobs with noise over exact air): every rank gathers
// every rank's trades, as many as one process reports, the same on every rank.
TEST(DistributedGlobalBuild, EveryRankHasEveryRanksMixedBoundTrades) {
    test::TempDir dir;
    const Dims3 dims{61, 45, 95};
    const OpenOptions open = test::write_noisy_ct_raw(dir, dims);
    GlobalBuildOptions o = coded();
    o.step.step = 80;  // 16 residual steps of E = 2
    o.max_error = 2;
    o.coarse_step_cap = 20;
    o.finer_lambda = 1;
    std::size_t single = 0;
    {
        auto s = open_volume((dir / "v.raw").string(), open);
        ContainerWriter writer(dir / "one.tamr", container_header(s->info(), o));
        single = build_global(*s, writer, o).finer_trades.size();
        writer.finish();
    }
    ASSERT_GE(single, 4u);
    std::vector<BuildReport> reports(3);
    run_local_group(3, [&](Communicator& comm) {
        auto s = open_volume((dir / "v.raw").string(), open);
        const ContainerHeader header = container_header(s->info(), o);
        DistributedContainerWriter writer(dir / "many.tamr", header, comm, global_row_order(header.octree()));
        GlobalBuildOptions mine = o;
        mine.communicator = &comm;
        reports[std::size_t(comm.rank())] = build_global(*s, writer, mine);
        writer.finish();
    });
    for (BuildReport& r : reports) std::sort(r.finer_trades.begin(), r.finer_trades.end());
    for (const BuildReport& r : reports) {
        EXPECT_EQ(r.finer_trades.size(), single);
        EXPECT_EQ(r.finer_trades, reports[0].finer_trades);
    }
}

TEST(DistributedGlobalBuild, TheLodErrorsAreThoseOfOneProcess) {
    test::TempDir dir;
    build_single(dir / "one.tamr", fixed_rank());
    build_distributed(3, dir / "three.tamr", fixed_rank());
    const auto one = ContainerReader::open(dir / "one.tamr"), three = ContainerReader::open(dir / "three.tamr");
    ASSERT_EQ(one->brick_count(), three->brick_count());
    std::size_t coarse = 0;
    for (std::uint64_t i = 0; i < one->brick_count(); ++i) {
        const BrickEntry& a = one->entry(i);
        const BrickEntry& b = three->entry(i);
        ASSERT_EQ(a.brick, b.brick);
        coarse += a.brick.level > 0;
        for (std::size_t k = 0; k < 2; ++k) EXPECT_NEAR(a.lod_errors[k], b.lod_errors[k], 1e-4 * (1 + a.lod_errors[k]));
    }
    EXPECT_GT(coarse, 0u);
}

TEST(DistributedGlobalBuild, AnOddInnerEdgeIsRefusedWithSeveralRanks) {
    test::TempDir dir;
    GlobalBuildOptions o = fixed_rank();
    o.inner = 15;
    try {
        build_distributed(2, dir / "x.tamr", o);
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("odd"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(std::filesystem::exists(dir / "x.tamr"));
}

// Tiled model-2 builds (one process, --memory; docs/decisions.md, "Tiled model-2 builds"):
// dims no tile edge divides, five levels at inner 16 (grid 13 x 10 x 5).
const char* const kWide = "synthetic:procedural:200,150,70";

// A budget whose tile is `tile` brick columns.
GlobalBuildOptions tiled(GlobalBuildOptions o, const Octree& octree, std::size_t tile) {
    o.memory = global_tiled_bytes(octree, o, tile);
    EXPECT_EQ(global_tile_bricks(octree, o), tile) << "the budget of tiles of " << tile;
    return o;
}

BuildReport build_to(const char* volume, const std::filesystem::path& out, const GlobalBuildOptions& options) {
    auto source = open_volume(volume);
    const ContainerHeader header = container_header(source->info(), options);
    SerialCommunicator one;
    DistributedContainerWriter writer(out, header, one, global_row_order(header.octree()));
    BuildReport r = build_global(*source, writer, options);
    writer.finish();
    return r;
}

TEST(TiledGlobalBuild, TheBudgetChoosesTheLargestTileThatFits) {
    auto source = open_volume(kWide);
    GlobalBuildOptions o = fixed_rank();
    const Octree octree(source->dims(), o.inner, o.border);
    o.memory = global_window_bytes(source->dims(), 200, 150, o);
    EXPECT_EQ(global_tile_bricks(octree, o), 0u);  // the whole plane fits: not tiled
    o.memory = 0;
    EXPECT_EQ(global_tile_bricks(octree, o), 0u);  // no bound
    for (std::size_t budget = 1 << 16; budget < global_window_bytes(source->dims(), 200, 150, o); budget += budget / 4) {
        o.memory = budget;
        const std::size_t tile = global_tile_bricks(octree, o);
        ASSERT_GE(tile, 1u);
        ASSERT_LT(tile, 13u);
        const std::size_t bytes = global_tiled_bytes(octree, o, tile);
        for (std::size_t other = 1; other < 13; ++other) {
            const std::size_t b = global_tiled_bytes(octree, o, other);
            if (bytes <= budget) {
                if (other > tile) EXPECT_GT(b, budget) << "tiles of " << other << " fit " << budget << " bytes too";
            } else {
                EXPECT_GE(b, bytes) << "none fits " << budget << " bytes, and tiles of " << other << " need less";
            }
        }
    }
}

// Tiles of 4 and 6 columns (budgets choose 2, 4 or 6 here): 3 and 2 levels built in units, the
// rest from the level-K slices. The HOOI sums tile by tile, so the bases differ from the untiled
// ones in their last bits, which moves a few core coefficients across a quantization boundary:
// the same bound as across ranks. The same tile gives the same bytes every time.
TEST(TiledGlobalBuild, IsReproducibleAndWithinRoundOffOfTheUntiledBuild) {
    auto source = open_volume(kWide);
    for (const GlobalBuildOptions& options : {fixed_rank(), coded()}) {
        const Octree octree(source->dims(), options.inner, options.border);
        test::TempDir dir;
        const BuildReport untiled = build_to(kWide, dir / "untiled.tamr", options);
        for (const std::size_t tile : {4, 6}) {
            const GlobalBuildOptions mine = tiled(options, octree, tile);
            const BuildReport r = build_to(kWide, dir / "a.tamr", mine);
            build_to(kWide, dir / "b.tamr", mine);
            EXPECT_EQ(test::read_bytes(dir / "a.tamr"), test::read_bytes(dir / "b.tamr")) << "tile " << tile << ", twice";
            expect_within_round_off(dir / "untiled.tamr", dir / "a.tamr", "tile " + std::to_string(tile), options);
            EXPECT_EQ(r.range.min, untiled.range.min);
            EXPECT_EQ(r.range.max, untiled.range.max);
            EXPECT_NEAR(r.level0_squared_error, untiled.level0_squared_error, 1e-3 * untiled.level0_squared_error);
            ASSERT_EQ(r.fits.size(), untiled.fits.size());
            for (std::size_t i = 0; i < r.fits.size(); ++i) EXPECT_NEAR(r.fits[i], untiled.fits[i], 1e-7);
            // The LOD errors are the untiled build's (their sums cross units at the coarse
            // levels), but where a core coefficient crossed a quantization boundary: that moves
            // its brick's error at full rank (the quantization noise): measured up to 0.8%.
            const auto a = ContainerReader::open(dir / "untiled.tamr"), b = ContainerReader::open(dir / "a.tamr");
            ASSERT_EQ(a->brick_count(), b->brick_count());
            double worst_lod = 0;
            for (std::uint64_t i = 0; i < a->brick_count(); ++i) {
                ASSERT_EQ(a->entry(i).brick, b->entry(i).brick);
                for (std::size_t k = 0; k < 2; ++k) {
                    const double ea = a->entry(i).lod_errors[k], eb = b->entry(i).lod_errors[k];
                    worst_lod = std::max(worst_lod, std::abs(ea - eb) / (1e-5 + ea));
                }
            }
            std::printf("  LOD errors differ by at most %.3g (relative)\n", worst_lod);
            EXPECT_LT(worst_lod, 1e-2) << "tile " << tile;
        }
        EXPECT_EQ(test::list_dir(dir.path()).size(), 3u);  // no partial container left by the writer
    }
}

// The units and the top levels alone: with the HOOI untiled (the same bases), every voxel of
// every level is the untiled build's, and so are the LOD errors up to the summation order of
// the coarse levels' sums over units.
TEST(TiledGlobalBuild, GivenTheSameBasesEqualsTheUntiledBuildVoxelForVoxel) {
    auto source = open_volume(kWide);
    for (const GlobalBuildOptions& options : {fixed_rank(), coded(), bounded()}) {
        const Octree octree(source->dims(), options.inner, options.border);
        test::TempDir dir;
        const BuildReport untiled = build_to(kWide, dir / "untiled.tamr", options);
        for (const std::size_t tile : {2, 4}) {
            GlobalBuildOptions mine = tiled(options, octree, tile);
            mine.hooi.tile = 1 << 20;
            const BuildReport r = build_to(kWide, dir / "a.tamr", mine);
            EXPECT_EQ(voxel_differences(dir / "untiled.tamr", dir / "a.tamr").first, 0.0) << "tile " << tile;
            EXPECT_EQ(r.payload_bytes, untiled.payload_bytes);
            // The HOOI's fits are equal; the final bases' (their core summed unit by unit) close.
            ASSERT_EQ(r.fits.size(), untiled.fits.size());
            for (std::size_t i = 0; i + 1 < r.fits.size(); ++i) EXPECT_EQ(r.fits[i], untiled.fits[i]);
            EXPECT_NEAR(r.fits.back(), untiled.fits.back(), 1e-7);  // float projections, other blocks
            const auto a = ContainerReader::open(dir / "untiled.tamr"), b = ContainerReader::open(dir / "a.tamr");
            std::size_t residuals = 0;
            for (std::uint64_t i = 0; i < a->brick_count(); ++i) {
                for (std::size_t k = 0; k < 2; ++k)
                    EXPECT_NEAR(a->entry(i).lod_errors[k], b->entry(i).lod_errors[k], 1e-7) << "tile " << tile << ", brick " << i;
                if (!b->entry(i).is_constant()) residuals += BrickPayload::parse(b->payload(i)).has_residual();
            }
            EXPECT_EQ(residuals > 0, options.max_error >= 0) << "tile " << tile;  // the bounded build does carry residuals
        }
    }
}

// Distributed and tiled: each rank builds its rows of level K - 1 in units (tile 2, K = 2: the
// 3 rows of level 1 go 1 + 2 to 2 ranks, 0 + 1 + 1 + 1 to 4: one rank builds no unit), then
// levels K and up by rows.
TEST(TiledGlobalBuild, DistributedIsReproducibleAndWithinRoundOffOfOneProcess) {
    auto source = open_volume(kWide);
    for (const GlobalBuildOptions& options : {fixed_rank(), coded()}) {
        const Octree octree(source->dims(), options.inner, options.border);
        test::TempDir dir;
        const BuildReport untiled = build_to(kWide, dir / "untiled.tamr", options);
        for (const int ranks : {2, 4}) {
            const GlobalBuildOptions mine = tiled(options, octree, 2);
            const auto first = build_distributed(ranks, dir / "a.tamr", mine, kWide);
            build_distributed(ranks, dir / "b.tamr", mine, kWide);
            EXPECT_EQ(test::read_bytes(dir / "a.tamr"), test::read_bytes(dir / "b.tamr")) << ranks << " ranks, twice";
            expect_within_round_off(dir / "untiled.tamr", dir / "a.tamr", std::to_string(ranks) + " ranks in tiles", options);
            for (const BuildReport& r : first) {
                EXPECT_NEAR(r.level0_squared_error, untiled.level0_squared_error, 1e-3 * untiled.level0_squared_error);
                EXPECT_EQ(r.payload_bytes, first[0].payload_bytes);
            }
        }
        EXPECT_EQ(test::list_dir(dir.path()).size(), 3u);
    }
}

TEST(TiledGlobalBuild, TheHosvdStartIsRefusedWhenThePlaneIsTiled) {
    auto source = open_volume(kWide);
    GlobalBuildOptions o = fixed_rank();
    o.hooi.init = Init::hosvd;
    o = tiled(o, Octree(source->dims(), o.inner, o.border), 2);
    test::RowRecorder recorder;
    try {
        build_global(*source, recorder, o);
        FAIL() << "no error";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("whole"), std::string::npos) << e.what();
    }
}

// The order the writer reproduces is the order the single-process builder adds its payloads.
TEST(GlobalRowOrder, IsTheOrderInWhichTheSingleProcessBuilderAddsPayloads) {
    test::RowRecorder recorder;
    auto source = open_volume("synthetic:procedural:40,30,250");
    GlobalBuildOptions o = fixed_rank();
    o.inner = 12;
    build_global(*source, recorder, o);
    const auto expected = global_row_order(Octree(source->dims(), o.inner, o.border));
    EXPECT_EQ(recorder.rows, expected);
    EXPECT_EQ(expected.size(), 21u + 11 + 6 + 3 + 2 + 1);  // every row of the six levels once
}

}  // namespace
}  // namespace tamr
