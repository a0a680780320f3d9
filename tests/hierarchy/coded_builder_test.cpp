// The bricked builder in rate–distortion mode (BrickedBuildOptions::step): coded bricks, the
// level-0 error it reports, constant bricks and rank truncation of what it stores.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>

#include "support/container_bytes.hpp"
#include "support/noisy_ct.hpp"
#include "support/raw_source.hpp"
#include "support/temp_dir.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

struct CodedBuild {
    std::shared_ptr<const ContainerReader> reader;
    BuildReport report;
};

CodedBuild build(const test::TempDir& dir, const Tensor<float>& volume, std::size_t inner, double step, const std::string& name) {
    auto source = test::raw_source(dir, volume, name + ".raw");
    BrickedBuildOptions options;
    options.inner = inner;
    options.border = 2;
    options.step.step = step;
    CodedBuild b;
    {
        ContainerWriter writer(dir / name, container_header(source->info(), options));
        b.report = build_bricked(*source, writer, options);
        writer.finish();
    }
    b.reader = ContainerReader::open(dir / name);
    return b;
}

double rmse(const Tensor<float>& a, const Tensor<float>& b) {
    EXPECT_EQ(a.shape(), b.shape());
    double sum = 0;
    for (std::size_t i = 0; i < a.numel(); ++i) {
        const double e = double(a.data()[i]) - double(b.data()[i]);
        sum += e * e;
    }
    return std::sqrt(sum / double(a.numel()));
}

// Blobs in [0, ~1], odd dims that no brick size divides.
Tensor<float> source_volume() { return blobs_volume(Shape{70, 45, 61}, 11); }

TEST(CodedBuilder, ReportedLevelZeroErrorIsTheErrorOfTheExtraction) {
    const Tensor<float> volume = source_volume();
    const double voxels = double(volume.numel());
    for (std::size_t inner : {28u, 60u}) {
        double previous_error = INFINITY, previous_bytes = 0;
        for (double step : {0.02, 0.005, 0.001}) {
            test::TempDir dir;
            const CodedBuild b = build(dir, volume, inner, step, "c.tamr");
            const std::string what = "inner " + std::to_string(inner) + ", step " + std::to_string(step);
            const ContainerHeader& h = b.reader->header();
            EXPECT_EQ(h.quantization.core, CoreQuantization::coded) << what;
            EXPECT_EQ(h.step, step) << what;
            EXPECT_EQ(h.rank, inner + 4) << what;  // the bound of every brick's ranks
            const Tensor<float> level0 = extract_region(*b.reader, ExtractRequest{});
            const double measured = rmse(level0, volume);
            const double reported = std::sqrt(b.report.level0_squared_error / voxels);
            EXPECT_NEAR(reported, measured, 1e-6 * measured) << what;
            // About the uniform quantizer's error; finer steps buy accuracy with bytes.
            EXPECT_LT(measured, 1.5 * step / std::sqrt(12.0)) << what;
            EXPECT_LT(measured, previous_error) << what;
            EXPECT_GT(double(b.report.payload_bytes), previous_bytes) << what;
            previous_error = measured;
            previous_bytes = double(b.report.payload_bytes);
        }
    }
}

// A model-2 container of `source` at inner 16, border 2, at `step` (0: the fixed-rank mode).
std::shared_ptr<const ContainerReader> build_model2(const test::TempDir& dir, VolumeSource& source, double step, BuildReport* report = nullptr) {
    GlobalBuildOptions options;
    options.inner = 16;
    options.border = 2;
    options.rank = global_bases_rank(source.dims(), 20);
    options.lod_ranks = default_lod_ranks(options.rank);
    options.step.step = step;
    const auto path = dir / (step > 0 ? "coded.tamr" : "plain.tamr");
    {
        ContainerWriter writer(path, container_header(source.info(), options));
        const BuildReport r = build_global(source, writer, options);
        if (report) *report = r;
        writer.finish();
    }
    return ContainerReader::open(path);
}

TEST(CodedBuilder, ModelTwoStoresSixteenBitBasesAndItsErrorIsTheExtractions) {
    const Tensor<float> volume = source_volume();
    test::TempDir dir;
    auto source = test::raw_source(dir, volume, "v.raw");
    for (const double step : {0.0, 0.004}) {
        BuildReport report;
        const auto reader = build_model2(dir, *source, step, &report);
        ASSERT_NE(reader->global_bases(), nullptr);
        // Only the rate–distortion mode quantizes the bases; the thesis's mode keeps float32.
        EXPECT_EQ(reader->global_bases()->quantized(), step > 0);
        EXPECT_EQ(reader->bases().size(), reader->global_bases()->bytes());
        if (step > 0) {
            const double measured = rmse(extract_region(*reader, ExtractRequest{}), volume);
            EXPECT_NEAR(std::sqrt(report.level0_squared_error / double(volume.numel())), measured, 1e-6 * measured);
            EXPECT_LT(measured, 1.5 * step / std::sqrt(12.0));
        }
    }
}

// Model 2's rate–distortion cores are projected from the brick's decomposed (inner) rows on
// bases orthonormal over those rows (bases section version 4): a full-rank core's norm is the
// inner samples' norm, not the block's with its borders; the fixed-rank mode keeps bases
// orthonormal over every row of the block. docs/decisions.md, "Coded borders".
TEST(CodedBuilder, ModelTwoCodedCoresHoldTheInnerSamplesOnly) {
    const Tensor<float> volume = source_volume();
    test::TempDir dir;
    auto source = test::raw_source(dir, volume, "v.raw");
    for (const double step : {0.0, 1e-4}) {
        const auto reader = build_model2(dir, *source, step);
        const GlobalBases& bases = *reader->global_bases();
        EXPECT_EQ(bases.inner_rows(), step > 0);
        const Octree& octree = reader->octree();
        // Columns orthonormal over the decomposed rows (coded) or the block (fixed rank).
        double worst = 0;
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(0)[n]; ++i) {
                const RowBlock& block = bases.block(0, n, i);
                const auto d = step > 0 ? GlobalBases::decomposed_rows(octree, 0, n, i) : GlobalBases::block_rows(octree, 0, n, i);
                for (std::size_t a = 0; a < block.basis.dim(1); ++a)
                    for (std::size_t c = 0; c < block.basis.dim(1); ++c) {
                        double dot = 0;
                        for (std::size_t r = d[0]; r < d[1]; ++r) dot += double(block.basis(r - block.first, a)) * block.basis(r - block.first, c);
                        worst = std::max(worst, std::abs(dot - (a == c ? 1.0 : 0.0)));
                    }
            }
        EXPECT_LT(worst, 2e-3) << "step " << step;
        if (step == 0) continue;
        std::size_t checked = 0;
        for (std::uint64_t node = 0; node < octree.brick_count(0); ++node) {
            if (reader->entry(node).is_constant()) continue;
            const BrickId id = octree.brick(node);
            double inner_squares = 0, block_squares = 0;
            std::array<std::array<std::size_t, 2>, 3> d, blk;
            for (std::size_t n = 0; n < 3; ++n)
                d[n] = GlobalBases::decomposed_rows(octree, 0, n, id.position[n]), blk[n] = GlobalBases::block_rows(octree, 0, n, id.position[n]);
            for (std::size_t z = blk[2][0]; z < blk[2][1]; ++z)
                for (std::size_t y = blk[1][0]; y < blk[1][1]; ++y)
                    for (std::size_t x = blk[0][0]; x < blk[0][1]; ++x) {
                        const double v = volume(x, y, z);
                        block_squares += v * v;
                        if (x >= d[0][0] && x < d[0][1] && y >= d[1][0] && y < d[1][1] && z >= d[2][0] && z < d[2][1]) inner_squares += v * v;
                    }
            if (block_squares < 1.1 * inner_squares) continue;  // too little of it border
            const TuckerModel<float> model = BrickPayload::parse(reader->payload(node)).model();
            double core_squares = 0;
            for (const float c : model.core.values()) core_squares += double(c) * c;
            EXPECT_NEAR(std::sqrt(core_squares), std::sqrt(inner_squares), 2e-3 * std::sqrt(inner_squares)) << "brick " << node;
            ++checked;
        }
        EXPECT_GT(checked, 3u);
    }
}

TEST(CodedBuilder, CodedBricksAreCodedPayloadsWithinTheHeaderRank) {
    test::TempDir dir;
    const CodedBuild b = build(dir, source_volume(), 28, 0.005, "c.tamr");
    const Octree& o = b.reader->octree();
    std::size_t coded = 0;
    bool ranks_differ = false;
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        const BrickEntry& e = b.reader->entry(id);
        if (e.is_constant()) continue;
        const auto bytes = b.reader->payload(id);
        const BrickPayload p = BrickPayload::parse(bytes);
        ASSERT_TRUE(p.coded()) << "brick " << id;
        EXPECT_EQ(p.kind(), PayloadKind::factors_and_core);
        EXPECT_EQ(p.dims(), (std::array<std::uint32_t, 3>{32, 32, 32}));
        // Level L is quantized at step * growth^L.
        EXPECT_FLOAT_EQ(p.step(), float(0.005 * std::pow(2.0, double(o.brick(id).level)))) << "brick " << id;
        const auto& r = p.ranks();
        EXPECT_EQ(e.rank, *std::max_element(r.begin(), r.end())) << "brick " << id;
        for (auto rn : r) EXPECT_LE(rn, 32u);
        ranks_differ |= r[0] != r[1] || r[1] != r[2];
        ++coded;
    }
    EXPECT_GT(coded, 0u);
    EXPECT_TRUE(ranks_differ) << "every brick kept the same rank in every mode";
}

TEST(CodedBuilder, TruncatingToRankKNeverIncreasesTheError) {
    test::TempDir dir;
    const Tensor<float> volume = source_volume();
    const CodedBuild b = build(dir, volume, 28, 0.002, "c.tamr");
    const std::size_t stored = b.reader->header().rank;
    ASSERT_EQ(stored, 32u);
    const double full = rmse(extract_region(*b.reader, ExtractRequest{}), volume);
    double previous = INFINITY;
    for (std::size_t k = 1; k <= stored; ++k) {
        ExtractRequest r;
        r.rank = k;
        const double e = rmse(extract_region(*b.reader, r), volume);
        EXPECT_LE(e, previous * (1 + 1e-6)) << "rank " << k << " after rank " << k - 1;
        previous = e;
    }
    EXPECT_NEAR(previous, full, 1e-9 * full);  // the stored rank is the full model
    ExtractRequest r;
    r.rank = 1;
    EXPECT_GT(rmse(extract_region(*b.reader, r), volume), 2 * full);  // truncation does cut
    r.rank = stored + 1;
    EXPECT_THROW(extract_region(*b.reader, r), InvalidArgument);
}

TEST(CodedBuilder, ConstantAndNearlyConstantRegionsBecomeConstantBricks) {
    // x < 28: a ramp; beyond: 3 exactly (y < 15) or 5 with noise far below the step (y >= 15).
    Tensor<float> v(Shape{60, 30, 30});
    std::mt19937_64 engine(2);
    std::uniform_real_distribution<double> tiny(-1e-4, 1e-4);
    for (std::size_t z = 0; z < 30; ++z)
        for (std::size_t y = 0; y < 30; ++y)
            for (std::size_t x = 0; x < 60; ++x)
                v(x, y, z) = x < 28 ? float(0.1 * double(x + y + z)) : y < 15 ? 3.f : float(5 + tiny(engine));
    test::TempDir dir;
    const double step = 0.01;
    const CodedBuild b = build(dir, v, 12, step, "k.tamr");
    EXPECT_GE(b.report.constant_per_level[0], 4u);
    const Octree& o = b.reader->octree();
    std::size_t coded = 0;
    for (std::uint64_t id = 0; id < o.brick_count(0); ++id) coded += !b.reader->entry(id).is_constant();
    EXPECT_GT(coded, 0u);
    const Tensor<float> back = extract_region(*b.reader, ExtractRequest{});
    for (std::size_t z = 0; z < 30; ++z)
        for (std::size_t y = 0; y < 30; ++y)
            for (std::size_t x = 44; x < 60; ++x) {
                if (y < 12) ASSERT_EQ(back(x, y, z), 3.f) << x << "," << y << "," << z;
                if (y >= 24) ASSERT_NEAR(back(x, y, z), 5.f, 2e-4) << x << "," << y << "," << z;
            }
    EXPECT_LT(rmse(back, v), step / std::sqrt(12.0) * 1.5);
}

// Only a coded brick's inner samples inside the volume are decomposed: the core's norm is
// theirs (the factors are orthonormal over those rows), not the gathered block's, which counts
// the border (the neighbours' samples) and, at the volume's edge, every repeated edge slice once
// per copy. The border's factor rows are fitted to the border's samples: the decoded border is
// close to the source there, far closer than repeating the brick's own edge would be. Outside
// the volume the decoded brick repeats the nearest inside sample, as gather does.
// docs/decisions.md, "Coded borders".
struct BorderErrors {
    double inner = 0, border = 0, repeat = 0;  // RMSEs; repeat: the brick's own edge instead
};

// Model 1 at `inner_edge`, or model 2 (inner_edge 0: build_model2's inner 16).
BorderErrors coded_border_errors(const Tensor<float>& volume, std::size_t inner_edge, double step) {
    test::TempDir dir;
    CodedBuild b;
    if (inner_edge > 0) {
        b = build(dir, volume, inner_edge, step, "edge.tamr");
    } else {
        auto source = test::raw_source(dir, volume, "v.raw");
        b.reader = build_model2(dir, *source, step);
    }
    const Octree& octree = b.reader->octree();
    const std::size_t size = octree.brick_size(), border = octree.border();
    std::size_t checked = 0, coarse = 0;
    double border_squares = 0, repeat_squares = 0, inner_squares = 0, border_count = 0, inner_count = 0;
    for (std::uint64_t node = 0; node < b.reader->brick_count(); ++node) {
        if (b.reader->entry(node).is_constant()) continue;
        const BrickId id = octree.brick(node);
        const auto origin = octree.stored_origin(id);
        const Dims3& dims = octree.level_dims(id.level);
        const auto inside = [&](std::size_t a, std::size_t i) { return origin[a] + std::int64_t(i) >= 0 && origin[a] + std::int64_t(i) < std::int64_t(dims[a]); };
        const auto clamped = [&](std::size_t a, std::size_t i) {
            return std::size_t(std::clamp<std::int64_t>(origin[a] + std::int64_t(i), 0, std::int64_t(dims[a]) - 1));
        };
        // Decomposed: the inner rows inside the level, or all inside rows of a thin edge brick.
        const auto inner = [&](std::size_t a, std::size_t i) {
            const auto d = GlobalBases::decomposed_rows(octree, id.level, a, id.position[a]);
            const std::int64_t g = origin[a] + std::int64_t(i);
            return g >= std::int64_t(d[0]) && g < std::int64_t(d[1]);
        };
        const Tensor<float> decoded = decode_brick(*b.reader, node, 0);
        // The decoded brick's largest difference between a sample and the inside sample nearest it.
        const auto nearest = [&](std::size_t a, std::size_t i) { return std::size_t(std::int64_t(clamped(a, i)) - origin[a]); };
        double outside_mismatch = 0;
        for (std::size_t z = 0; z < size; ++z)
            for (std::size_t y = 0; y < size; ++y)
                for (std::size_t x = 0; x < size; ++x)
                    outside_mismatch = std::max(outside_mismatch, double(std::abs(decoded(x, y, z) - decoded(nearest(0, x), nearest(1, y), nearest(2, z)))));
        EXPECT_LT(outside_mismatch, 1e-5) << "brick " << node << " at level " << id.level;
        if (id.level > 0) {
            ++coarse;  // coarser levels: their samples are averages, not the volume's
            continue;
        }
        double decomposed_squares = 0;
        for (std::size_t z = 0; z < size; ++z)
            for (std::size_t y = 0; y < size; ++y)
                for (std::size_t x = 0; x < size; ++x) {
                    if (!inside(0, x) || !inside(1, y) || !inside(2, z)) continue;
                    const double v = volume(clamped(0, x), clamped(1, y), clamped(2, z));
                    const double e = double(decoded(x, y, z)) - v;
                    if (inner(0, x) && inner(1, y) && inner(2, z)) {
                        decomposed_squares += v * v;
                        inner_squares += e * e, ++inner_count;
                        continue;
                    }
                    // A border sample inside the volume, against the brick's inner sample nearest it.
                    const auto own = [&](std::size_t a, std::size_t i) { return std::clamp(i, border, size - border - 1); };
                    const double r = double(decoded(own(0, x), own(1, y), own(2, z))) - v;
                    border_squares += e * e, repeat_squares += r * r, ++border_count;
                }
        const TuckerModel<float> model = BrickPayload::parse(b.reader->payload(node)).model();
        double core_squares = 0;
        for (const float c : model.core.values()) core_squares += double(c) * c;
        // Model 2's cores lie on bases of the global rank: at most the inner samples' norm.
        if (inner_edge > 0)
            EXPECT_NEAR(std::sqrt(core_squares), std::sqrt(decomposed_squares), 1e-3 * std::sqrt(decomposed_squares)) << "brick " << node;
        else
            EXPECT_LT(std::sqrt(core_squares), (1 + 1e-3) * std::sqrt(decomposed_squares)) << "brick " << node;
        ++checked;
    }
    EXPECT_GT(checked, 3u);
    EXPECT_GT(coarse, 0u) << "no coded brick above level 0";
    EXPECT_GT(border_count, 0);
    return {std::sqrt(inner_squares / inner_count), std::sqrt(border_squares / border_count), std::sqrt(repeat_squares / border_count)};
}

TEST(CodedBuilder, CodedBricksDecomposeTheirInnerSamplesAndFitTheirBorders) {
    // Blobs with noise and a thin shell: a border slice holds detail no inner slice has, so the
    // fit only beats repeating the edge (measured 0.094 against 0.114).
    const BorderErrors blobs = coded_border_errors(source_volume(), 12, 1e-4);
    EXPECT_LT(blobs.inner, 1e-4);
    EXPECT_LT(blobs.border, 0.95 * blobs.repeat) << "inner " << blobs.inner;
    // A sum of three separable fields: every slice is a combination of the inner ones, so the
    // fitted border is exact but for the quantization of what it is fitted to (measured 4.1e-5,
    // 3 times the inner error, against 0.30 for repeating the edge).
    Tensor<float> separable(Shape{70, 45, 61});
    for (std::size_t z = 0; z < 61; ++z)
        for (std::size_t y = 0; y < 45; ++y)
            for (std::size_t x = 0; x < 70; ++x) {
                double v = 0;
                for (int r = 1; r <= 3; ++r) v += std::sin(0.07 * r * double(x) + r) * std::cos(0.05 * r * double(y)) * (1 + 0.01 * r * double(z));
                separable(x, y, z) = float(v);
            }
    const BorderErrors exact = coded_border_errors(separable, 12, 1e-4);
    EXPECT_LT(exact.inner, 1e-4);
    EXPECT_LT(exact.border, 10 * exact.inner) << "repeating the edge: " << exact.repeat;
    EXPECT_GT(exact.repeat, 1000 * exact.border);
    // Model 2 extends its bases' border rows by least squares (m V S^-1, damped), coded at their
    // column's step (bases version 5; version 4 gave them their own 16-bit scale): on the same
    // field they are about as exact as the inside, far below the step (measured 6.5e-6 against
    // 2.1e-6 inside; version 4: 7.4e-5 and 8.1e-5; version 3 clamped them: 0.016).
    // docs/decisions.md, "Model-2 border rows on their own scale".
    const BorderErrors global = coded_border_errors(separable, 0, 1e-4);
    EXPECT_LT(global.inner, 1e-4);
    EXPECT_LT(global.border, 5 * global.inner) << "repeating the edge: " << global.repeat;
    EXPECT_LT(global.border, 0.1 * 1e-4) << "repeating the edge: " << global.repeat;
    EXPECT_GT(global.repeat, 1000 * global.border);
}

// A brick's floor (docs/decisions.md, "Brick floors"): the blobs over a background of exact
// zeros, as a CT's air; bricks across the edge ring into it, and their floors snap it back.
TEST(CodedBuilder, FloorsSnapTheRingingBackgroundInBothModelsAndTheErrorIsTheExtractions) {
    Tensor<float> volume = source_volume();
    for (float& v : volume.values()) v = v < 0.35f ? 0.f : v;
    test::TempDir dir;
    auto source = test::raw_source(dir, volume, "v.raw");
    BuildReport report1, report2;
    const auto model1 = [&] {
        BrickedBuildOptions options;
        options.inner = 12;
        options.border = 2;
        options.step.step = 0.02;
        {
            ContainerWriter writer(dir / "m1.tamr", container_header(source->info(), options));
            report1 = build_bricked(*source, writer, options);
            writer.finish();
        }
        return ContainerReader::open(dir / "m1.tamr");
    }();
    const auto model2 = build_model2(dir, *source, 0.02, &report2);
    for (const auto& [reader, report] : {std::pair{model1, report1}, std::pair{model2, report2}}) {
        const std::string what = reader->name();
        std::size_t floors = 0;
        for (std::uint64_t n = 0; n < reader->brick_count(); ++n) floors += reader->entry(n).floor.active;
        EXPECT_GT(floors, 0u) << what;
        const Tensor<float> level0 = extract_region(*reader, ExtractRequest{});
        const double measured = rmse(level0, volume);
        EXPECT_NEAR(std::sqrt(report.level0_squared_error / double(volume.numel())), measured, 1e-6 * measured) << what;
        // The same container with its floors cleared decodes worse, and with fewer exact zeros.
        test::ContainerBytes c{test::read_bytes(reader->name())};
        for (std::uint64_t n = 0; n < c.brick_count(); ++n)
            c.entry_put(n, test::ContainerBytes::kEntryFlags,
                        c.entry_get<std::uint32_t>(n, test::ContainerBytes::kEntryFlags) & ~BrickEntry::kFloor);
        c.reseal();
        test::write_bytes(dir / "plain.tamr", c.bytes);
        const Tensor<float> plain = extract_region(*ContainerReader::open(dir / "plain.tamr"), ExtractRequest{});
        EXPECT_LT(measured, 0.95 * rmse(plain, volume)) << what;
        const auto zeros = [](const Tensor<float>& t) { return std::count(t.values().begin(), t.values().end(), 0.f); };
        EXPECT_GT(zeros(level0), zeros(plain)) << what;
    }
}

// The error-bounded mode (BrickedBuildOptions::max_error, GlobalBuildOptions::max_error;
// brick_residual.hpp), both models: at full rank every level-0 voxel extracts within the bound,
// lossless at 0 for integers; a lower rank decodes the Tucker part alone; the reported error is
// the extraction's.
TEST(CodedBuilder, ResidualsHoldTheBoundAtFullRankInEveryTypeAndBothModels) {
    test::TempDir dir;
    std::mt19937 rng(21);
    std::normal_distribution<float> noise(0.f, 3.f);
    struct Case {
        DType type;
        double max_error;
    };
    for (const Case c : {Case{DType::u8, 0}, Case{DType::u8, 2}, Case{DType::i16, 1}, Case{DType::f32, 0.5}}) {
        // Blobs over a flat background of 10, with noise on them: a CT's body and air; below z = 14
        // a flat 50 +- 1, whose bricks become constant at a mean that is not a whole number.
        Tensor<float> volume = source_volume();
        for (float& v : volume.values()) v = v < 0.35f ? 10.f : 10.f + 200.f * v + noise(rng);
        for (std::size_t z = 0; z < 14; ++z)
            for (std::size_t y = 0; y < volume.dim(1); ++y)
                for (std::size_t x = 0; x < volume.dim(0); ++x) volume(x, y, z) = 50.f + float(int(rng() % 3) - 1);
        const std::string name = std::string(dtype_name(c.type));
        write_raw(dir / (name + ".raw"), volume.view(), c.type);
        OpenOptions open;
        open.dims = Dims3{volume.dim(0), volume.dim(1), volume.dim(2)};
        open.dtype = c.type;
        auto source = open_volume((dir / (name + ".raw")).string(), open);
        Tensor<float> original(volume.shape(), uninitialized);
        for (std::size_t i = 0; i < volume.numel(); ++i) original.data()[i] = float(as_sample(volume.data()[i], c.type));
        BrickedBuildOptions model1;
        model1.inner = 12;
        model1.border = 2;
        model1.step.step = 20;
        model1.max_error = c.max_error;
        GlobalBuildOptions model2;
        model2.inner = 16;
        model2.border = 2;
        model2.rank = global_bases_rank(source->dims(), 20);
        model2.lod_ranks = default_lod_ranks(model2.rank);
        model2.step.step = 20;
        model2.max_error = c.max_error;
        for (const bool global : {false, true}) {
            const std::string what = name + (global ? " model 2" : " model 1");
            const auto path = dir / (name + (global ? "2" : "1") + ".tamr");
            BuildReport report;
            {
                ContainerWriter writer(path, global ? container_header(source->info(), model2) : container_header(source->info(), model1));
                report = global ? build_global(*source, writer, model2) : build_bricked(*source, writer, model1);
                writer.finish();
            }
            const auto reader = ContainerReader::open(path);
            std::size_t residuals = 0;
            for (std::uint64_t n = 0; n < reader->brick_count(); ++n)
                if (!reader->entry(n).is_constant()) residuals += BrickPayload::parse(reader->payload(n)).has_residual();
            EXPECT_GT(residuals, 0u) << what;
            // Read as floats (constant bricks included) and as `tamr extract` writes it, in the sample type.
            Tensor<float> level0 = extract_region(*reader, ExtractRequest{});
            double worst = 0;
            for (std::size_t i = 0; i < level0.numel(); ++i) worst = std::max(worst, std::abs(double(level0.data()[i]) - double(original.data()[i])));
            EXPECT_LE(worst, c.max_error) << what;
            for (float& v : level0.values()) v = float(as_sample(v, c.type));
            const double measured = rmse(level0, original);
            EXPECT_NEAR(std::sqrt(report.level0_squared_error / double(volume.numel())), measured, 1e-6 * measured + 1e-12) << what;
            // Below full rank the residual does not apply: the Tucker part alone, far outside the bound.
            ExtractRequest low;
            low.rank = 2;
            const Tensor<float> truncated = extract_region(*reader, low);
            double low_worst = 0;
            for (std::size_t i = 0; i < truncated.numel(); ++i)
                low_worst = std::max(low_worst, std::abs(double(truncated.data()[i]) - double(original.data()[i])));
            EXPECT_GT(low_worst, 4 * c.max_error + 1) << what;
        }
    }
    // A bound needs the rate–distortion mode and a type a float holds exactly.
    BrickedBuildOptions fixed;
    fixed.max_error = 1;
    auto source = test::raw_source(dir, source_volume());
    ContainerWriter writer(dir / "bad.tamr", container_header(source->info(), fixed));
    EXPECT_THROW(build_bricked(*source, writer, fixed), InvalidArgument);
    BrickedBuildOptions zero = fixed;
    zero.step.step = 0.1;
    zero.max_error = 0;  // f32: 0 is no bound a float residual can hold
    EXPECT_THROW(build_bricked(*source, writer, zero), InvalidArgument);
    GlobalBuildOptions global;
    global.max_error = 0;
    global.step.step = 0.1;
    EXPECT_THROW(build_global(*source, writer, global), InvalidArgument);
}

// At a step so coarse that level 0's Tucker part is nothing (the residual codes it; the smallest
// bounded file may lie there), the coarser levels, which have no residual, keep the capped step
// (coarse_step_cap) and still show the volume; without the cap every brick there is constant.
TEST(CodedBuilder, TheCoarseStepCapKeepsTheCoarserLevelsOfAResidualOnlyLevelZero) {
    test::TempDir dir;
    std::mt19937 rng(4);
    std::normal_distribution<float> noise(0.f, 2.f);
    Tensor<float> volume = source_volume();
    for (float& v : volume.values()) v = std::clamp(20.f + 200.f * v + noise(rng), 0.f, 255.f);
    write_raw(dir / "u8.raw", volume.view(), DType::u8);
    OpenOptions open;
    open.dims = Dims3{volume.dim(0), volume.dim(1), volume.dim(2)};
    open.dtype = DType::u8;
    auto source = open_volume((dir / "u8.raw").string(), open);
    for (const bool global : {false, true}) {
        double level1_rmse[2] = {0, 0};
        for (const double cap : {0.0, 8.0}) {
            BrickedBuildOptions model1;
            model1.inner = 12;
            model1.border = 2;
            GlobalBuildOptions model2;
            model2.inner = 16;
            model2.border = 2;
            model2.rank = global_bases_rank(source->dims(), 20);
            model2.lod_ranks = default_lod_ranks(model2.rank);
            model1.step.step = model2.step.step = 1e6;
            model1.max_error = model2.max_error = 1;
            model1.coarse_step_cap = model2.coarse_step_cap = cap;
            const auto path = dir / (std::string(global ? "m2" : "m1") + (cap > 0 ? "cap" : "") + ".tamr");
            {
                ContainerWriter writer(path, global ? container_header(source->info(), model2) : container_header(source->info(), model1));
                global ? build_global(*source, writer, model2) : build_bricked(*source, writer, model1);
                writer.finish();
            }
            const auto reader = ContainerReader::open(path);
            std::size_t coarse_coded = 0;
            for (std::uint64_t n = 0; n < reader->brick_count(); ++n)
                coarse_coded += reader->octree().brick(n).level > 0 && !reader->entry(n).is_constant();
            EXPECT_EQ(coarse_coded > 0, cap > 0) << global << " " << cap;
            // Level 1 against the source averaged over 2^3 (clamped at the far edges).
            const Tensor<float> level1 = extract_region(*reader, ExtractRequest{1, 0, {}});
            double sum = 0;
            for (std::size_t z = 0; z < level1.dim(2); ++z)
                for (std::size_t y = 0; y < level1.dim(1); ++y)
                    for (std::size_t x = 0; x < level1.dim(0); ++x) {
                        double mean = 0;
                        for (std::size_t d = 0; d < 8; ++d)
                            mean += std::round(volume(std::min(2 * x + (d & 1), volume.dim(0) - 1), std::min(2 * y + (d >> 1 & 1), volume.dim(1) - 1),
                                                      std::min(2 * z + (d >> 2), volume.dim(2) - 1)));
                        sum += std::pow(double(level1(x, y, z)) - mean / 8, 2);
                    }
            level1_rmse[cap > 0] = std::sqrt(sum / double(level1.numel()));
        }
        EXPECT_LT(level1_rmse[1], 0.5 * level1_rmse[0]) << global << ": " << level1_rmse[1] << " against " << level1_rmse[0];
    }
}

TEST(CodedBuilder, BadStepsAreRejected) {
    test::TempDir dir;
    auto source = test::raw_source(dir, source_volume());
    for (double step : {std::numeric_limits<double>::infinity()}) {
        BrickedBuildOptions options;
        options.step.step = step;
        ContainerHeader h;
        h.dims = {70, 45, 61};
        ContainerWriter writer(dir / "bad.tamr", h);
        EXPECT_THROW(build_bricked(*source, writer, options), InvalidArgument) << step;
    }
    BrickedBuildOptions growth;
    growth.step.step = 0.01;
    growth.level_step_growth = 0.5;
    ContainerHeader h;
    h.dims = {70, 45, 61};
    ContainerWriter writer(dir / "bad.tamr", h);
    EXPECT_THROW(build_bricked(*source, writer, growth), InvalidArgument);
    // A bad rate–distortion weight, in both models, before any work (model 2: before its HOOI).
    for (const double rdo : {-1.0, std::numeric_limits<double>::quiet_NaN()}) {
        BrickedBuildOptions bricked;
        bricked.step = {0.01, 1, 0.1, rdo};
        try {
            ContainerWriter w(dir / "bad1.tamr", h);
            build_bricked(*source, w, bricked);
            ADD_FAILURE() << "model 1 took rdo " << rdo;
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("rdo"), std::string::npos) << e.what();
        }
        GlobalBuildOptions global;
        global.inner = 16;
        global.border = 2;
        global.rank = 16;
        global.step = {0.01, 1, 0.1, rdo};
        ContainerWriter w(dir / "bad2.tamr", h);
        try {
            build_global(*source, w, global);
            ADD_FAILURE() << "model 2 took rdo " << rdo;
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("rdo"), std::string::npos) << e.what();
        }
    }
    // Mixed bounds' slope: NaN (one bound) or >= 0 (+inf: one bound, its trades reported); a
    // negative one is refused in both models.
    for (const double lambda : {-1.0, -std::numeric_limits<double>::infinity()}) {
        BrickedBuildOptions bricked;
        bricked.step.step = 0.01;
        bricked.max_error = 2;
        bricked.finer_lambda = lambda;
        try {
            ContainerWriter w(dir / "bad3.tamr", h);
            build_bricked(*source, w, bricked);
            ADD_FAILURE() << "model 1 took finer lambda " << lambda;
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("finer lambda"), std::string::npos) << e.what();
        }
        GlobalBuildOptions global;
        global.inner = 16;
        global.border = 2;
        global.rank = 16;
        global.step.step = 0.01;
        global.max_error = 2;
        global.finer_lambda = lambda;
        try {
            ContainerWriter w(dir / "bad4.tamr", h);
            build_global(*source, w, global);
            ADD_FAILURE() << "model 2 took finer lambda " << lambda;
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("finer lambda"), std::string::npos) << e.what();
        }
    }
}

// finer_lambda = +inf: the container of one bound everywhere, byte for byte, with the trades a
// finite slope's build reports (the same bricks' saved error and bits), in both models: a
// target mixes a bound it has built without another build for the trades.
TEST(CodedBuilder, AnInfiniteFinerLambdaBuildsOneBoundAndReportsTheTrades) {
    test::TempDir dir;
    const Dims3 dims{40, 36, 30};
    const Tensor<float> v = blobs_volume(Shape{dims[0], dims[1], dims[2]}, 5);
    std::mt19937 rng(5);
    const std::vector<std::uint8_t> samples = test::noisy_body(v, rng, 3);
    Tensor<float> values(Shape{dims[0], dims[1], dims[2]});
    std::copy(samples.begin(), samples.end(), values.data());
    write_raw(dir / "v.raw", values.view(), DType::u8);
    OpenOptions open;
    open.dims = dims;
    open.dtype = DType::u8;
    for (const bool global : {false, true}) {
        std::vector<std::vector<std::array<double, 2>>> trades;
        std::vector<std::string> bytes;
        for (const double lambda : {double(NAN), double(INFINITY), 2.0}) {
            auto source = open_volume((dir / "v.raw").string(), open);
            BrickedBuildOptions bricked;
            bricked.inner = 12;
            bricked.border = 2;
            bricked.step.step = 20;
            bricked.max_error = 3;
            bricked.finer_lambda = lambda;
            GlobalBuildOptions model2;
            model2.inner = 12;
            model2.border = 2;
            model2.rank = global_bases_rank(dims, 16);
            model2.lod_ranks = default_lod_ranks(model2.rank);
            model2.step.step = 20;
            model2.max_error = 3;
            model2.finer_lambda = lambda;
            const ContainerHeader h = global ? container_header(source->info(), model2) : container_header(source->info(), bricked);
            const auto path = dir / ("b" + std::to_string(bytes.size()) + ".tamr");
            ContainerWriter w(path, h);
            BuildReport r = global ? build_global(*source, w, model2) : build_bricked(*source, w, bricked);
            w.finish();
            std::sort(r.finer_trades.begin(), r.finer_trades.end());
            trades.push_back(r.finer_trades);
            bytes.push_back(test::read_bytes(path));
        }
        EXPECT_TRUE(trades[0].empty()) << global;
        ASSERT_FALSE(trades[1].empty()) << global;
        EXPECT_EQ(trades[1], trades[2]) << global;
        EXPECT_TRUE(bytes[0] == bytes[1]) << global;
        EXPECT_FALSE(bytes[1] == bytes[2]) << global;  // the finite slope did take the finer bound somewhere
    }
}

}  // namespace
}  // namespace tamr
