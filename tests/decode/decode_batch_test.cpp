// Batched decoding of both models against the reference reconstruction, 16-bit output, and
// many threads decoding through one cache at once (this suite also runs under ThreadSanitizer:
// make test-tsan).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <thread>

#include "support/planted.hpp"
#include "support/raw_source.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/brick_cache.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

std::shared_ptr<const ContainerReader> build(const test::TempDir& dir, const char* name, bool global, std::size_t border) {
    auto source = test::raw_source(dir, blobs_volume(Shape{45, 38, 33}, 4));
    const auto path = dir / name;
    if (global) {
        GlobalBuildOptions b;
        b.inner = 16;
        b.border = border;
        b.rank = 6;
        b.lod_ranks = {6};
        ContainerWriter w(path, container_header(source->info(), b));
        build_global(*source, w, b);
        w.finish();
    } else {
        BrickedBuildOptions b;
        b.inner = 12;
        b.border = 2;
        b.rank = 6;
        ContainerWriter w(path, container_header(source->info(), b));
        build_bricked(*source, w, b);
        w.finish();
    }
    return ContainerReader::open(path);
}

// The reference: the payload's float model (dequantized), truncated, reconstructed by the
// TTM chain of module tucker; model 2 with its bases as the factors.
Tensor<float> reference(const ContainerReader& r, std::uint64_t node, std::size_t k) {
    const BrickEntry& e = r.entry(node);
    const std::size_t s = r.octree().brick_size();
    if (e.is_constant()) {
        Tensor<float> t(Shape{s, s, s});
        t.fill(e.constant);
        return t;
    }
    const BrickPayload p = BrickPayload::parse(r.payload(node));
    TuckerModel<float> m = p.model();
    if (r.global_bases()) {
        const BrickId id = r.octree().brick(node);
        for (std::size_t n = 0; n < 3; ++n) m.factors.push_back(r.global_bases()->decode_factor(id.level, n, id.position[n]));
    }
    std::vector<std::size_t> ks(3);
    for (std::size_t n = 0; n < 3; ++n) ks[n] = std::min(k == 0 ? m.core.dim(n) : k, m.core.dim(n));
    return reconstruct(m.truncated(ks));
}

struct Case {
    const char* name;
    bool global;
    std::size_t border;
};

class DecodeBatch : public ::testing::TestWithParam<Case> {};

TEST_P(DecodeBatch, EqualsTheReferenceAtEveryRankAndInSixteenBits) {
    test::TempDir dir;
    const auto r = build(dir, "c.tamr", GetParam().global, GetParam().border);
    const std::size_t s = r->octree().brick_size(), voxels = s * s * s;
    std::vector<std::uint64_t> nodes(r->brick_count());
    for (std::uint64_t i = 0; i < nodes.size(); ++i) nodes[i] = i;
    std::reverse(nodes.begin(), nodes.end());  // any order
    std::vector<float> out(nodes.size() * voxels);
    std::vector<std::uint16_t> out16(nodes.size() * voxels);
    const double lo = r->header().range.min, hi = r->header().range.max;
    for (const std::size_t k : {std::size_t{0}, std::size_t{1}, std::size_t{3}, std::size_t{6}}) {
        decode_bricks(*r, nodes, k, std::span<float>(out));
        decode_bricks(*r, nodes, k, std::span<std::uint16_t>(out16));
        for (std::size_t i = 0; i < nodes.size(); ++i) {
            const Tensor<float> want = reference(*r, nodes[i], k);
            const TensorView<const float> got(out.data() + i * voxels, Shape{s, s, s});
            EXPECT_LT(test::max_abs_difference<float>(got, want.view()), 1e-4 * (hi - lo)) << "brick " << nodes[i] << " rank " << k;
            for (std::size_t v = 0; v < voxels; v += 97) {
                const double code = std::clamp((double(want.data()[v]) - lo) / (hi - lo) * 65535.0, 0.0, 65535.0);
                EXPECT_NEAR(out16[i * voxels + v], code, 1.0);
            }
        }
    }
    std::vector<float> small(voxels);
    EXPECT_THROW(decode_bricks(*r, nodes, 0, std::span<float>(small)), InvalidArgument);
    const std::uint64_t missing[] = {r->brick_count()};
    EXPECT_THROW(decode_bricks(*r, missing, 0, std::span<float>(small)), InvalidArgument);
    const std::uint64_t one[] = {0};
    EXPECT_THROW(decode_bricks(*r, one, 7, std::span<float>(small)), InvalidArgument);
}

// A renderer's loader parses a payload for the GPU, and decodes a brick whose residual applies
// from that parse (decode_parsed_brick): the same 16-bit voxels as decode_bricks, at every rank,
// in both models' error-bounded containers; a constant brick or a short output is refused.
TEST(DecodeParsedBrick, EqualsDecodeBricksForBoundedBricksOfBothModels) {
    test::TempDir dir;
    auto source = test::raw_source(dir, blobs_volume(Shape{45, 38, 33}, 4));
    for (const bool global : {false, true}) {
        const auto path = dir / (global ? "g.tamr" : "b.tamr");
        if (global) {
            GlobalBuildOptions b;
            b.inner = 16;
            b.rank = 20;
            b.lod_ranks = {8, 20};
            b.step.step = 0.05;
            b.max_error = 0.004;
            b.coarse_step_cap = 0.02;
            ContainerWriter w(path, container_header(source->info(), b));
            build_global(*source, w, b);
            w.finish();
        } else {
            BrickedBuildOptions b;
            b.inner = 12;
            b.step.step = 0.05;
            b.max_error = 0.004;
            b.coarse_step_cap = 0.02;
            ContainerWriter w(path, container_header(source->info(), b));
            build_bricked(*source, w, b);
            w.finish();
        }
        const auto r = ContainerReader::open(path);
        const std::size_t s = r->octree().brick_size(), voxels = s * s * s;
        std::vector<std::uint16_t> want(voxels), got(voxels);
        std::size_t residuals = 0;
        for (std::uint64_t node = 0; node < r->brick_count(); ++node) {
            if (r->entry(node).is_constant()) {
                EXPECT_THROW(decode_parsed_brick(*r, node, BrickPayload{}, 0, std::span(got)), InvalidArgument);
                continue;
            }
            for (const std::size_t k : {std::size_t{0}, std::size_t{2}}) {
                PayloadLimits limits;
                limits.max_edge = static_cast<std::uint32_t>(s);
                limits.shells = k;
                const BrickPayload payload = BrickPayload::parse(r->payload(node), "brick", limits);
                residuals += k == 0 && payload.has_residual();
                decode_bricks(*r, std::span(&node, 1), k, std::span(want));
                decode_parsed_brick(*r, node, payload, k, std::span(got));
                ASSERT_EQ(got, want) << global << " brick " << node << " rank " << k;
                std::vector<std::uint16_t> small(voxels - 1);
                EXPECT_THROW(decode_parsed_brick(*r, node, payload, k, std::span(small)), InvalidArgument);
            }
        }
        EXPECT_GT(residuals, 0u) << global;
    }
}

TEST_P(DecodeBatch, ManyThreadsExtractingThroughOneSmallCacheAgreeWithOneThread) {
    test::TempDir dir;
    const auto r = build(dir, "c.tamr", GetParam().global, GetParam().border);
    const Tensor<float> serial = extract_region(*r, ExtractRequest{0, 4, {}});
    const std::size_t s = r->octree().brick_size();
    DecodedBrickCache cache(5 * s * s * s * sizeof(float));  // far fewer than the bricks: constant eviction
    std::vector<std::thread> threads;
    std::vector<double> worst(6, 0);
    for (std::size_t t = 0; t < worst.size(); ++t)
        threads.emplace_back([&, t] {
            for (int repeat = 0; repeat < 3; ++repeat) {
                const std::size_t rank = (t + repeat) % 2 ? 4 : 2;
                const Tensor<float> got = extract_region(*r, ExtractRequest{0, rank, {}}, &cache);
                if (rank == 4) worst[t] = std::max(worst[t], test::max_abs_difference<float>(got.view(), serial.view()));
            }
        });
    for (auto& t : threads) t.join();
    for (const double w : worst) EXPECT_EQ(w, 0.0);
    const DecodedBrickCache::Counters c = cache.counters();
    EXPECT_GT(c.evictions, 0u);
    EXPECT_LE(c.bytes, cache.budget());
}

// Extraction writes each output voxel from the inner part of the one brick that holds it (its
// output is not zero-filled first, so a voxel left out would show as garbage), and the streamed
// slabs of extract() are the same voxels.
TEST_P(DecodeBatch, ExtractionPlacesEveryVoxelFromItsBrickAndStreamsTheSameSlabs) {
    test::TempDir dir;
    const auto r = build(dir, "c.tamr", GetParam().global, GetParam().border);
    const Octree& octree = r->octree();
    // Inside the level, and up to its far end (the clipped last bricks), at levels 0 and 1.
    const Dims3 one = octree.level_dims(1);
    for (const auto& [level, box] : {std::pair{std::size_t{0}, Box{{3, 5, 2}, {41, 37, 31}}},
                                     std::pair{std::size_t{0}, Box{{7, 0, 4}, {45, 38, 33}}},
                                     std::pair{std::size_t{1}, Box{{1, 2, 0}, one}}}) {
    SCOPED_TRACE("level " + std::to_string(level) + " box to " + dims_to_string(box.end));
    const Tensor<float> got = extract_region(*r, ExtractRequest{level, 0, box});
    const double range = r->header().range.max - r->header().range.min;
    std::map<std::uint64_t, Tensor<float>> references;
    double worst = 0;
    for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
        for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
            for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) {
                BrickId id;
                id.level = static_cast<std::uint32_t>(level);
                id.position = {std::uint32_t(x / octree.inner()), std::uint32_t(y / octree.inner()), std::uint32_t(z / octree.inner())};
                const std::uint64_t node = octree.node_id(id);
                auto it = references.find(node);
                if (it == references.end()) it = references.emplace(node, reference(*r, node, 0)).first;
                const Box in = octree.inner_box(id);
                const std::size_t b = octree.border();
                const double want = it->second(x - in.begin[0] + b, y - in.begin[1] + b, z - in.begin[2] + b);
                worst = std::max(worst, std::abs(double(got(x - box.begin[0], y - box.begin[1], z - box.begin[2])) - want));
            }
    EXPECT_LT(worst, 1e-4 * range);
    EXPECT_GT(references.size(), level == 0 ? 8u : 1u) << "the box should cross several bricks";
    std::vector<float> streamed(got.numel(), -1.f);
    const std::size_t plane = box.size()[0] * box.size()[1];
    std::size_t slabs = 0;
    extract(*r, ExtractRequest{level, 0, box}, [&](std::size_t z, std::size_t depth, std::span<const float> data) {
        ASSERT_EQ(data.size(), plane * depth);
        std::copy(data.begin(), data.end(), streamed.begin() + plane * z);
        ++slabs;
    });
    EXPECT_GE(slabs, level == 0 ? 2u : 1u);
    EXPECT_TRUE(std::equal(streamed.begin(), streamed.end(), got.data()));
    }
    // A box the wrong way round is refused before anything is allocated for it.
    EXPECT_THROW(extract_region(*r, ExtractRequest{0, 0, Box{{9, 0, 0}, {3, 5, 5}}}), InvalidArgument);
}

INSTANTIATE_TEST_SUITE_P(Models, DecodeBatch,
                         ::testing::Values(Case{"bricked", false, 2}, Case{"global_border6", true, 6},
                                           Case{"global_border3", true, 3}, Case{"global_border0", true, 0}),
                         [](const auto& info) { return std::string(info.param.name); });

}  // namespace
}  // namespace tamr
