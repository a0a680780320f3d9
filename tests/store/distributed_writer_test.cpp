// Distributed model-1 builds (issue 18): N ranks of one local group (threads, the collectives
// of core/communicator) build one container that equals the single-process one byte for byte.
// The same code runs under MPI (tests/apps/mpi_test.sh runs it with mpirun).
#include "tamr/store/distributed_writer.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "support/noisy_ct.hpp"
#include "support/row_recorder.hpp"
#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/octree.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

// Dims that no brick edge divides; three levels at inner 28 (four rows at level 0 for z = 95).
const char* const kVolume = "synthetic:procedural:61,45,95";

BrickedBuildOptions fixed_rank() {
    BrickedBuildOptions o;
    o.rank = 12;
    return o;
}

BrickedBuildOptions coded() {
    BrickedBuildOptions o;
    o.inner = 20;  // five rows at level 0
    o.step.step = 0.01;
    return o;
}

// The error-bounded mode: residuals on level 0, the coarser levels at the capped step.
BrickedBuildOptions bounded() {
    BrickedBuildOptions o = coded();
    o.step.step = 0.05;
    o.max_error = 0.004;
    o.coarse_step_cap = 0.02;
    return o;
}

BuildReport build_single(const std::filesystem::path& out, const BrickedBuildOptions& options) {
    auto source = open_volume(kVolume);
    ContainerWriter writer(out, container_header(source->info(), options));
    BuildReport r = build_bricked(*source, writer, options);
    writer.finish();
    return r;
}

// Every rank opens its own source, as ranks of an MPI job do.
std::vector<BuildReport> build_distributed(int ranks, const std::filesystem::path& out, BrickedBuildOptions options) {
    std::vector<BuildReport> reports(static_cast<std::size_t>(ranks));
    run_local_group(ranks, [&](Communicator& comm) {
        auto source = open_volume(kVolume);
        const ContainerHeader header = container_header(source->info(), options);
        DistributedContainerWriter writer(out, header, comm, bricked_row_order(header.octree()));
        BrickedBuildOptions mine = options;
        mine.communicator = &comm;
        reports[std::size_t(comm.rank())] = build_bricked(*source, writer, mine);
        writer.finish();
    });
    return reports;
}

class DistributedBuild : public ::testing::TestWithParam<int> {};

TEST_P(DistributedBuild, EqualsTheSingleProcessContainerByteForByte) {
    const int ranks = GetParam();
    for (const BrickedBuildOptions& options : {fixed_rank(), coded()}) {
        test::TempDir dir;
        const BuildReport single = build_single(dir / "one.tamr", options);
        const auto reports = build_distributed(ranks, dir / "many.tamr", options);
        EXPECT_EQ(test::read_bytes(dir / "many.tamr"), test::read_bytes(dir / "one.tamr")) << ranks << " ranks";
        for (const BuildReport& r : reports) {
            // Every rank reports the whole build: reduced counts, the same error sum exactly.
            EXPECT_EQ(r.payload_bytes, single.payload_bytes);
            EXPECT_EQ(r.constant_per_level, single.constant_per_level);
            EXPECT_EQ(r.rank_sum, single.rank_sum);
            EXPECT_EQ(r.level0_squared_error, single.level0_squared_error);
            EXPECT_EQ(r.range.min, single.range.min);
            EXPECT_EQ(r.range.max, single.range.max);
        }
        // Only the container is left: the spools were unlinked, rank 0's temporary renamed.
        EXPECT_EQ(test::list_dir(dir.path()).size(), 2u);
    }
}

// More ranks than rows at level 0 (4): some ranks build nothing at some levels.
INSTANTIATE_TEST_SUITE_P(Ranks, DistributedBuild, ::testing::Values(1, 2, 3, 6));

// Mixed bounds (docs/decisions.md, "Mixed bounds") on 8-bit samples, a body of blobs with noise
// of 3 units over exact air: every rank gathers every rank's trades (the single-process build's
// in another order), each brick's choice is its own, so the container equals the single-process
// one byte for byte, at a slope where some bricks take the finer bound and some do not; tiles
// (memory bounded in x and y) change nothing either.
TEST(DistributedBuild, MixedBoundsEqualTheSingleProcessBuild) {
    test::TempDir dir;
    const Dims3 dims{61, 45, 95};
    const OpenOptions open = test::write_noisy_ct_raw(dir, dims);
    const auto source = [&] { return open_volume((dir / "v.raw").string(), open); };
    BrickedBuildOptions o = coded();
    o.step.step = 80;  // 16 residual steps of E = 2, as the error-bounded family starts
    o.max_error = 2;
    o.coarse_step_cap = 20;
    o.finer_lambda = 1;
    const auto single = [&](const std::filesystem::path& out) {
        auto s = source();
        ContainerWriter writer(out, container_header(s->info(), o));
        BuildReport r = build_bricked(*s, writer, o);
        writer.finish();
        return r;
    };
    // The trades do not depend on the slope: the median one splits the bricks.
    std::vector<double> slopes;
    for (const auto& [saved, bits] : single(dir / "probe.tamr").finer_trades)
        if (saved > 0 && bits > 0) slopes.push_back(saved / bits);
    ASSERT_GE(slopes.size(), 4u);
    std::nth_element(slopes.begin(), slopes.begin() + std::ptrdiff_t(slopes.size() / 2), slopes.end());
    o.finer_lambda = slopes[slopes.size() / 2];
    BuildReport one = single(dir / "one.tamr");
    std::sort(one.finer_trades.begin(), one.finer_trades.end());
    // Also in tiles of 2 x 2 brick columns (memory bounded in x and y), alone and distributed.
    const std::size_t edge = 2 * o.inner + 2 * o.border;
    BrickedBuildOptions bounded_memory = o;
    bounded_memory.memory = bricked_window_bytes(edge, edge, o) + 1;
    ASSERT_EQ(bricked_tile_bricks(Octree(dims, o.inner, o.border), bounded_memory), 2u);
    for (const auto& [ranks, tiles] : {std::pair{2, false}, std::pair{3, false}, std::pair{1, true}, std::pair{3, true}}) {
        const auto out = dir / ("many" + std::to_string(ranks) + (tiles ? "t" : "") + ".tamr");
        std::vector<BuildReport> reports(static_cast<std::size_t>(ranks));
        run_local_group(ranks, [&](Communicator& comm) {
            auto s = source();
            const ContainerHeader header = container_header(s->info(), o);
            DistributedContainerWriter writer(out, header, comm, bricked_row_order(header.octree()));
            BrickedBuildOptions mine = o;
            if (ranks > 1) mine.communicator = &comm;
            if (tiles) mine.memory = bounded_memory.memory;
            reports[std::size_t(comm.rank())] = build_bricked(*s, writer, mine);
            writer.finish();
        });
        EXPECT_EQ(test::read_bytes(out), test::read_bytes(dir / "one.tamr")) << ranks << " ranks, tiled " << tiles;
        for (BuildReport& r : reports) {
            std::sort(r.finer_trades.begin(), r.finer_trades.end());
            EXPECT_EQ(r.finer_trades, one.finer_trades) << ranks << " ranks, tiled " << tiles;
            EXPECT_EQ(r.level0_squared_error, one.level0_squared_error) << ranks << " ranks, tiled " << tiles;
        }
    }
}

// Memory bounded in X and Y: a budget below the whole plane's windows gives square tiles of
// brick columns; 2 x 2 tiles over a 6 x 5 grid leave partial tiles on both edges.
const char* const kWide = "synthetic:procedural:150,130,95";

BrickedBuildOptions tiled(BrickedBuildOptions o) {
    const std::size_t edge = 2 * o.inner + 2 * o.border;
    o.memory = bricked_window_bytes(edge, edge, o) + 1;
    return o;
}

TEST(TiledBuild, TheBudgetChoosesTheLargestTileThatFits) {
    auto source = open_volume(kWide);
    const BrickedBuildOptions o = tiled(fixed_rank());
    const Octree octree(source->dims(), o.inner, o.border);
    EXPECT_EQ(bricked_tile_bricks(octree, o), 2u);
    BrickedBuildOptions roomy = o;
    roomy.memory = bricked_window_bytes(150, 130, o);
    EXPECT_EQ(bricked_tile_bricks(octree, roomy), 0u);  // the whole plane fits: not tiled
    roomy.memory = 0;
    EXPECT_EQ(bricked_tile_bricks(octree, roomy), 0u);  // no bound
    roomy.memory = 1;
    EXPECT_EQ(bricked_tile_bricks(octree, roomy), 1u);  // never below one brick column
}

TEST(TiledBuild, EqualsTheUntiledContainerByteForByteAlsoDistributed) {
    for (const BrickedBuildOptions& options : {fixed_rank(), coded(), bounded()}) {
        test::TempDir dir;
        BuildReport untiled;
        {
            auto source = open_volume(kWide);
            ContainerWriter writer(dir / "untiled.tamr", container_header(source->info(), options));
            untiled = build_bricked(*source, writer, options);
            writer.finish();
        }
        if (options.max_error >= 0) {  // the bounded build does carry residuals
            const auto reader = ContainerReader::open(dir / "untiled.tamr");
            std::size_t residuals = 0;
            for (std::uint64_t n = 0; n < reader->brick_count(); ++n)
                if (!reader->entry(n).is_constant()) residuals += BrickPayload::parse(reader->payload(n)).has_residual();
            EXPECT_GT(residuals, 0u);
        }
        for (const int ranks : {1, 3}) {
            const auto out = dir / ("tiled" + std::to_string(ranks) + ".tamr");
            std::vector<BuildReport> reports(static_cast<std::size_t>(ranks));
            run_local_group(ranks, [&](Communicator& comm) {
                auto source = open_volume(kWide);
                const ContainerHeader header = container_header(source->info(), options);
                DistributedContainerWriter writer(out, header, comm, bricked_row_order(header.octree()));
                BrickedBuildOptions mine = tiled(options);
                if (ranks > 1) mine.communicator = &comm;
                reports[std::size_t(comm.rank())] = build_bricked(*source, writer, mine);
                writer.finish();
            });
            EXPECT_EQ(test::read_bytes(out), test::read_bytes(dir / "untiled.tamr")) << ranks << " ranks";
            EXPECT_EQ(reports[0].level0_squared_error, untiled.level0_squared_error);
            EXPECT_EQ(reports[0].payload_bytes, untiled.payload_bytes);
        }
    }
}

// The order the writer reproduces is the order the single-process builder adds its payloads.
TEST(BrickedRowOrder, IsTheOrderInWhichTheSingleProcessBuilderAddsPayloads) {
    test::RowRecorder recorder;
    auto source = open_volume("synthetic:procedural:40,30,250");
    BrickedBuildOptions o;
    o.inner = 12;
    o.rank = 4;
    build_bricked(*source, recorder, o);
    const auto expected = bricked_row_order(Octree(source->dims(), o.inner, o.border));
    EXPECT_EQ(recorder.rows, expected);
    EXPECT_EQ(expected.size(), 21u + 11 + 6 + 3 + 2 + 1);  // every row of the six levels once
}

// A source that fails at slice `fail_at` (a disk error on one rank).
class FailingSource final : public VolumeSource {
public:
    FailingSource(std::unique_ptr<VolumeSource> inner, std::size_t fail_at)
        : VolumeSource(inner->info(), inner->name()), inner_(std::move(inner)), fail_at_(fail_at) {}

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        if (z0 + depth > fail_at_) throw IoError("disk gone at slice " + std::to_string(fail_at_));
        inner_->read_slab(z0, depth, std::span(out, dims()[0] * dims()[1] * depth));
    }

private:
    std::unique_ptr<VolumeSource> inner_;
    std::size_t fail_at_;
};

TEST(DistributedBuild, ARankThatFailsFailsTheGroupAndLeavesTheOldOutput) {
    test::TempDir dir;
    test::write_bytes(dir / "out.tamr", "the old container");
    const BrickedBuildOptions options = fixed_rank();
    try {
        run_local_group(3, [&](Communicator& comm) {
            std::unique_ptr<VolumeSource> source = open_volume(kVolume);
            if (comm.rank() == 2) source = std::make_unique<FailingSource>(std::move(source), 80);
            const ContainerHeader header = container_header(source->info(), options);
            DistributedContainerWriter writer(dir / "out.tamr", header, comm, bricked_row_order(header.octree()));
            BrickedBuildOptions mine = options;
            mine.communicator = &comm;
            build_bricked(*source, writer, mine);
            writer.finish();
        });
        FAIL() << "no error";
    } catch (const IoError& e) {
        // The failing rank's own error, not the others' "rank 2 failed".
        EXPECT_NE(std::string(e.what()).find("disk gone at slice 80"), std::string::npos) << e.what();
    }
    EXPECT_EQ(test::read_bytes(dir / "out.tamr"), "the old container");
    EXPECT_EQ(test::list_dir(dir.path()).size(), 1u);  // no temporary left behind
}

}  // namespace
}  // namespace tamr
