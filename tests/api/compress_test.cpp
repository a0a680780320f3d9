// The writing facade: a caller's array in any memory order, a file, and the rate–distortion
// mode give the containers `tamr compress` gives; bad options are refused before anything is
// written over.
#include "tamr/api/compress.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "support/noisy_ct.hpp"
#include "support/temp_dir.hpp"
#include "tamr/api/container.hpp"
#include "tamr/core/error.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

const Dims3 kDims{41, 36, 30};

Tensor<float> volume() { return make_procedural_source(kDims)->read_all(); }

TEST(Compress, AnArrayInEitherOrderAndItsFileGiveTheSameVoxels) {
    test::TempDir dir;
    const Tensor<float> v = volume();
    // The same samples z fastest (a Fortran-order numpy array of shape (z, y, x)).
    std::vector<float> z_fastest(v.numel());
    for (std::size_t z = 0; z < kDims[2]; ++z)
        for (std::size_t y = 0; y < kDims[1]; ++y)
            for (std::size_t x = 0; x < kDims[0]; ++x) z_fastest[z + kDims[2] * (y + kDims[1] * x)] = v(x, y, z);
    ArrayView fortran;
    fortran.data = z_fastest.data();
    fortran.dims = kDims;
    fortran.strides = {std::ptrdiff_t(kDims[2] * kDims[1]), std::ptrdiff_t(kDims[2]), 1};
    write_raw(dir / "v.raw", v.view(), DType::f32);
    CompressOptions o;
    o.rank = 8;
    for (const ModelType model : {ModelType::bricked, ModelType::global}) {
        o.model = model;
        compress(ArrayView::contiguous(v.data(), DType::f32, kDims), dir / "a.tamr", o);
        compress(fortran, dir / "f.tamr", o);
        OpenOptions raw;
        raw.dims = kDims;
        raw.dtype = DType::f32;
        const CompressReport r = compress((dir / "v.raw").string(), dir / "r.tamr", o, raw);
        EXPECT_EQ(r.file_bytes, std::filesystem::file_size(dir / "r.tamr"));
        EXPECT_EQ(r.header.model, model);
        const Tensor<float> a = Container::open(dir / "a.tamr").read();
        const Tensor<float> f = Container::open(dir / "f.tamr").read();
        const Tensor<float> b = Container::open(dir / "r.tamr").read();
        EXPECT_EQ(std::memcmp(a.data(), f.data(), a.numel() * sizeof(float)), 0);
        EXPECT_EQ(std::memcmp(a.data(), b.data(), a.numel() * sizeof(float)), 0);
        // And it approximates the volume: far better than its mean everywhere.
        Tensor<float> mean(v.shape());
        double sum = 0;
        for (std::size_t i = 0; i < v.numel(); ++i) sum += v.data()[i];
        for (std::size_t i = 0; i < v.numel(); ++i) mean.data()[i] = float(sum / double(v.numel()));
        EXPECT_GT(compare(v.view(), a.view()).psnr_db(), compare(v.view(), mean.view()).psnr_db() + 3) << int(model);
    }
}

TEST(Compress, TheRateDistortionModeMeetsItsTargetAndReportsItsTrials) {
    test::TempDir dir;
    const Tensor<float> v = volume();
    CompressOptions o;
    o.psnr = 45;
    std::vector<CompressProgress> calls;
    std::vector<std::string> messages;
    o.progress = [&](const CompressProgress& p) { calls.push_back(p); };
    o.message = [&](const std::string& m) { messages.push_back(m); };
    const CompressReport r = compress(ArrayView::contiguous(v.data(), DType::f32, kDims), dir / "c.tamr", o);
    ASSERT_FALSE(r.trials.empty());
    EXPECT_LT(r.kept, r.trials.size());
    EXPECT_EQ(r.target, "psnr 45 dB");
    EXPECT_GE(r.level0_psnr, 45);
    EXPECT_LE(r.level0_psnr, 46.5);
    const double measured = compare(v.view(), Container::open(dir / "c.tamr").read().view()).psnr_db();
    EXPECT_NEAR(measured, r.level0_psnr, 0.01);
    EXPECT_NEAR(r.trials[r.kept].bits_per_voxel, 8.0 * double(r.file_bytes) / double(v.numel()), 1e-9);
    // A phase per trial, each reaching its total; a message per trial.
    ASSERT_FALSE(calls.empty());
    EXPECT_EQ(calls.back().done, calls.back().total);
    EXPECT_EQ(calls.back().unit, "bricks");
    EXPECT_GE(messages.size(), r.trials.size());
    // No trial file is left next to the output.
    std::size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
    EXPECT_EQ(files, 1u);
}

// A brick probe's report: one probe per edge not kept (`edges` are all it tries), each no
// better a trade-off, PSNR - 6.5 log2(bits), than trial 1's; and the one file it leaves.
void expect_probed(const CompressReport& r, std::size_t kept, std::vector<std::size_t> edges, const test::TempDir& dir) {
    ASSERT_EQ(r.probes.size(), edges.size() - 1);
    std::vector<std::size_t> tried{kept};
    for (const auto& p : r.probes) tried.push_back(p.edge);
    std::sort(tried.begin(), tried.end());
    std::sort(edges.begin(), edges.end());
    EXPECT_EQ(tried, edges);
    const auto merit = [](double psnr, double bits) { return psnr - 6.5 * std::log2(bits); };
    const double range = double(r.header.range.max - r.header.range.min);
    const StepTrial& first = r.trials.front();
    for (const auto& p : r.probes)
        EXPECT_GE(merit(20 * std::log10(range / first.rmse), first.bits_per_voxel), merit(p.psnr, p.bits_per_voxel)) << p.edge;
    std::size_t files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
    EXPECT_EQ(files, 1u);
}

// A --bpv search of `v` (dims) with `model` and `brick` (0: the probe's) into dir / c.tamr.
CompressReport search(const Tensor<float>& v, const Dims3& dims, ModelType model, double bpv, std::size_t brick,
                      const test::TempDir& dir) {
    CompressOptions o;
    o.model = model;
    o.bits_per_voxel = bpv;
    o.brick = brick;
    return compress(ArrayView::contiguous(v.data(), DType::f32, dims), dir / "c.tamr", o);
}

// Model 1 with a target and no --brick: trial 1 is built at 44^3, 64^3 and 32^3 at the same
// step, and the search goes on with the edge of the largest PSNR - 6.5 log2(bits)
// (docs/decisions.md, "Brick probe"); the other builds leave no file behind. A given edge has
// no probe. The dental volume's tilted texture prefers 64^3 (measured at 96^3, --bpv 2: merit
// 39.1 against 38.1 at 44^3); the cranium CT keeps 44^3 (CliCodedCranium.TargetsAreMetOnTheSharedCraniumCt).
TEST(Compress, TheBrickProbeKeepsTheEdgeOfTheBetterTradeOff) {
    const Dims3 dims{96, 96, 96};
    const Tensor<float> v = make_dental_source(dims)->read_all();
    for (const std::size_t brick : {0u, 44u}) {
        test::TempDir dir;
        const CompressReport r = search(v, dims, ModelType::bricked, 2, brick, dir);
        const std::size_t kept = r.header.octree().brick_size();
        EXPECT_EQ(kept, brick ? brick : 64u);
        if (brick) EXPECT_TRUE(r.probes.empty());
        else expect_probed(r, kept, {kCodedBrickEdge, kCodedProbeEdges[0], kCodedProbeEdges[1]}, dir);
        // The kept file is the kept edge's search's, within its target.
        EXPECT_LE(8.0 * double(r.file_bytes) / double(v.numel()), 2.0);
        EXPECT_EQ(Container::open(dir / "c.tamr").reader().octree().brick_size(), kept);
    }
}

// Model 2's probe tries inner edges 24, 64 and 32 ("Model-2 coded bricks of 24³") the same way.
TEST(Compress, ModelTwosBrickProbeKeepsTheInnerEdgeOfTheBestTradeOff) {
    const Dims3 dims{72, 64, 40};
    const Tensor<float> v = make_dental_source(dims)->read_all();
    for (const std::size_t brick : {0u, 32u}) {
        test::TempDir dir;
        const CompressReport r = search(v, dims, ModelType::global, 1, brick, dir);
        const std::size_t kept = r.header.inner;
        if (brick) {
            EXPECT_EQ(kept, brick);
            EXPECT_TRUE(r.probes.empty());
        } else {
            expect_probed(r, kept, {kCodedGlobalEdge, kCodedGlobalProbeEdges[0], kCodedGlobalProbeEdges[1]}, dir);
        }
        EXPECT_LE(8.0 * double(r.file_bytes) / double(v.numel()), 1.0);
        EXPECT_EQ(Container::open(dir / "c.tamr").reader().header().inner, kept);
    }
}

// A target's search on a sample of the slabs (docs/decisions.md, "Trials on a sample of the
// slabs"): the brick probe and the step search on 1 in 2 of the 64-slice slabs, then the whole
// volume from the step they point to. The target is met by a whole build (the kept file is the
// one a --step build at its step and edge writes), no probe of the whole volume is built, and
// no sample's file stays.
TEST(Compress, ATargetSearchedOnASampleOfTheSlabsIsMetByAWholeBuild) {
    const Dims3 dims{40, 36, 256};
    const Tensor<float> v = make_procedural_source(dims)->read_all();
    for (const ModelType model : {ModelType::bricked, ModelType::global}) {
        test::TempDir dir;
        CompressOptions o;
        o.model = model;
        o.psnr = 40;
        o.trial_sample = 2;
        std::vector<std::string> messages;
        o.message = [&](const std::string& m) { messages.push_back(m); };
        const auto array = ArrayView::contiguous(v.data(), DType::f32, dims);
        const CompressReport r = compress(array, dir / "c.tamr", o);
        EXPECT_EQ(r.sample_stride, 2u);
        EXPECT_GE(r.sample_trials.size(), 3u);  // the probe's three edges at least
        EXPECT_TRUE(r.probes.empty());
        EXPECT_TRUE(r.target_met);
        const double measured = compare(v.view(), Container::open(dir / "c.tamr").read().view()).psnr_db();
        EXPECT_GE(measured, 40);
        EXPECT_LE(measured, 41);
        EXPECT_NEAR(measured, r.level0_psnr, 0.01);
        EXPECT_NE(std::find_if(messages.begin(), messages.end(),
                               [](const std::string& m) { return m.find("sample builds on 1 in 2 of the 64-slice slabs") != std::string::npos; }),
                  messages.end());
        std::size_t files = 0;
        for (const auto& e : std::filesystem::directory_iterator(dir.path())) files += e.is_regular_file();
        EXPECT_EQ(files, 1u);
        // The kept file is a whole build.
        CompressOptions again;
        again.model = model;
        again.step = r.trials[r.kept].step;
        again.brick = model == ModelType::global ? r.header.inner : r.header.octree().brick_size();
        (void)compress(array, dir / "step.tamr", again);
        EXPECT_TRUE(test::read_bytes(dir / "c.tamr") == test::read_bytes(dir / "step.tamr"));
    }
    // What 0 chooses: no sample below 2^26 voxels or 8 slabs; else at least 2 of the slabs, 1 in 8 at most.
    EXPECT_EQ(auto_trial_sample({256, 256, 256}), 1u);
    EXPECT_EQ(auto_trial_sample({4096, 4096, 448}), 1u);
    EXPECT_EQ(auto_trial_sample({512, 512, 512}), 4u);
    EXPECT_EQ(auto_trial_sample({256, 256, 1285}), 8u);
    EXPECT_EQ(auto_trial_sample({2048, 2048, 4096}), 8u);
}

// The error-bounded family on a sample of the slabs (verify_bounded_family): its step walk,
// brick probe and bisection of the bound on the sample, then the whole volume from the bound
// and step the sample settled on, moved while the whole volume disagrees, and mixed with its
// neighbour. The kept file is bounded, holds its bound, is within the target, and is about as
// small (an error) or as good (a size) as the family's on the whole volume alone, in fewer
// whole builds (measured: the same files, in 7 and 5 whole builds against 16 and 22). On this
// volume the sample's step walk prefers 272 where the whole volume prefers 68 (1.03 against
// 1.04 bits/voxel on the sample, 1.06 against 1.04 whole): the whole volume then mixes the
// bounds at the sample's walked step, 68, where it agrees that step is better.
TEST(Compress, TheErrorBoundedFamilyOnASampleOfTheSlabsKeepsAFileAsGoodInFewerWholeBuilds) {
    const Dims3 dims{24, 24, 256};
    const Tensor<float> v = blobs_volume(Shape{dims[0], dims[1], dims[2]}, 5);
    std::mt19937 rng(3);
    const std::vector<std::uint8_t> samples = test::noisy_body(v, rng);
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, dims);
    for (const bool size : {false, true}) {
        test::TempDir dir;
        CompressReport r[2];
        int aims = 0;
        for (const std::size_t stride : {1u, 2u}) {
            CompressOptions o;
            if (size) o.bits_per_voxel = 2;  // the plain file's RMSE near 2.5
            else o.psnr = 45;  // an RMSE of 1.43
            o.trial_sample = stride;
            o.message = [&](const std::string& m) { aims += stride == 2 && m.find("its error-bounded trials aim at") != std::string::npos; };
            r[stride - 1] = compress(view, dir / (stride == 1 ? "whole.tamr" : "sample.tamr"), o);
        }
        // A size is aimed at on the sample as far off the goal as the sample's plain files ran
        // against the whole volume's (sample_bits_ratio); an error is not.
        EXPECT_EQ(aims, size ? 1 : 0);
        const CompressReport& whole = r[0];
        const CompressReport& sampled = r[1];
        ASSERT_FALSE(std::isnan(sampled.max_error)) << size;
        EXPECT_FALSE(std::isnan(whole.max_error)) << size;
        EXPECT_TRUE(sampled.target_met);
        std::size_t bounded = 0;
        for (const StepTrial& t : sampled.sample_trials) bounded += !std::isnan(t.max_error);
        EXPECT_GE(bounded, 5u) << size;  // the step walk at least, on the sample
        EXPECT_LT(sampled.trials.size() + 2, whole.trials.size()) << size;
        const double bits = sampled.trials[sampled.kept].bits_per_voxel;
        if (size) {
            EXPECT_LE(bits, 2);
            EXPECT_LE(sampled.level0_rmse, 1.02 * whole.level0_rmse);
        } else {
            EXPECT_LE(sampled.level0_rmse, 255 * std::pow(10.0, -45.0 / 20));
            EXPECT_LE(bits, 1.02 * whole.trials[whole.kept].bits_per_voxel);
        }
        const Tensor<float> back = Container::open(dir / "sample.tamr").read();
        for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_LE(std::abs(double(back.data()[i]) - double(samples[i])), sampled.max_error) << i;
        std::size_t files = 0;
        for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
        EXPECT_EQ(files, 2u);
    }
}

TEST(Compress, ContradictoryOptionsAreRefusedAndAnOldOutputStays) {
    test::TempDir dir;
    const Tensor<float> v = volume();
    test::write_bytes(dir / "old.tamr", "old");
    const ArrayView a = ArrayView::contiguous(v.data(), DType::f32, kDims);
    const auto refused = [&](CompressOptions o) {
        EXPECT_THROW(compress(a, dir / "old.tamr", o), InvalidArgument);
        EXPECT_EQ(test::read_bytes(dir / "old.tamr"), "old");
    };
    CompressOptions o;
    o.psnr = 40;
    o.bits_per_voxel = 1;
    refused(o);
    o = {};
    o.psnr = 40;
    o.quant = "B:8log";
    refused(o);
    o = {};
    o.deadzone = 0.2;  // a tuning of the rate–distortion mode without it
    refused(o);
    o = {};
    o.rdo = 0;  // the same
    refused(o);
    o = {};
    o.lod_ranks = {4};  // model 2 only
    refused(o);
    o = {};
    o.brick = 4;
    refused(o);
    o = {};
    o.model = ModelType::global;
    o.quant = "U:8lin B:8log";  // model 2's bases are float32
    refused(o);
    o = {};
    o.step = -1;
    refused(o);
    o = {};
    o.max_error = 0;  // f32: a float residual holds no bound of 0
    refused(o);
    o = {};
    o.max_error = 0.01;
    o.psnr = 40;  // the bound sets the error itself
    refused(o);
    o = {};
    o.max_error = 1e-12;  // below the float spacing of the values: refused before any build
    refused(o);
    for (const double step : {double(NAN), 0.5}) {
        o = {};
        o.step = step;  // a fixed rank or a given step: no search to sample
        o.trial_sample = 2;
        refused(o);
    }
    EXPECT_THROW(compress(ArrayView::contiguous(nullptr, DType::f32, kDims), dir / "old.tamr", {}), InvalidArgument);
    EXPECT_EQ(test::read_bytes(dir / "old.tamr"), "old");
}

// The error-bounded mode without a step: the search walks the Tucker step toward the smallest
// file and keeps it; the file is lossless (a bound of 0 on 16-bit samples) in both models.
TEST(Compress, TheErrorBoundedModeKeepsTheSmallestTrialAndIsLossless) {
    test::TempDir dir;
    Tensor<float> v = volume();
    double lo = INFINITY, hi = -INFINITY;
    for (float x : v.values()) lo = std::min(lo, double(x)), hi = std::max(hi, double(x));
    std::vector<std::uint16_t> samples(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i) samples[i] = std::uint16_t(std::lround(3000 * (v.data()[i] - lo) / (hi - lo)));
    for (const ModelType model : {ModelType::bricked, ModelType::global}) {
        CompressOptions o;
        o.model = model;
        o.max_error = 0;
        const CompressReport r = compress(ArrayView::contiguous(samples.data(), DType::u16, kDims), dir / "b.tamr", o);
        // The start, the walk (one step up and, where that does not shrink the file, one down, or
        // on until it grows), the two midpoints beside the best.
        ASSERT_GE(r.trials.size(), 5u);
        for (const StepTrial& t : r.trials) EXPECT_GE(t.bits_per_voxel, r.trials[r.kept].bits_per_voxel);
        EXPECT_EQ(r.level0_rmse, 0.0);
        EXPECT_EQ(8.0 * double(std::filesystem::file_size(dir / "b.tamr")) / double(v.numel()), r.trials[r.kept].bits_per_voxel);
        const Tensor<float> back = Container::open(dir / "b.tamr").read();
        for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_EQ(back.data()[i], float(samples[i])) << i;
    }
}

// A size target on a sample whose plain file is within a few sample units: the plain search
// stops at its first whole file within the size, the error-bounded family runs, and the plain
// search is finished only where the family's best is not 1 dB better than the plain file would
// be. A noisy body at 3 bits/voxel is lossless within it (the plain search stops: one plain
// whole build); a smooth body with little noise at 1 bit/voxel is not clearly better (it goes
// on, and the better of the two is kept, as without the stop: within the size and at least as
// good as every plain trial within it).
TEST(Compress, ASizeTargetOnASampleFinishesThePlainSearchOnlyWhereTheFamilyIsNotClearlyBetter) {
    const Dims3 dims{24, 24, 256};
    const Tensor<float> v = blobs_volume(Shape{dims[0], dims[1], dims[2]}, 5);
    std::mt19937 rng(3);
    // A noisy body (as test::noisy_body) whose slabs 1 and 3, the sample's, have four times the
    // noise of slabs 0 and 2: the sample's files run larger than the whole volume's, so the
    // plain search's first whole file falls well inside the size.
    std::normal_distribution<float> unit(0.f, 1.f);
    std::vector<std::uint8_t> noisy(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i) {
        const float sigma = (i / (dims[0] * dims[1] * 64)) % 2 ? 4.f : 1.f;
        noisy[i] = v.data()[i] < 0.35f ? 0 : std::uint8_t(std::clamp(std::lround(40 + 150 * v.data()[i] + sigma * unit(rng)), 0L, 255L));
    }
    std::normal_distribution<float> noise(0.f, 0.7f);
    std::vector<std::uint8_t> smooth(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i) smooth[i] = std::uint8_t(std::clamp(std::lround(40 + 200 * v.data()[i] + noise(rng)), 0L, 255L));
    for (const bool stops : {true, false}) {
        test::TempDir dir;
        CompressOptions o;
        o.bits_per_voxel = stops ? 3 : 1;
        o.trial_sample = 2;
        std::vector<std::string> messages;
        o.message = [&](const std::string& m) { messages.push_back(m); };
        const auto view = ArrayView::contiguous((stops ? noisy : smooth).data(), DType::u8, dims);
        const CompressReport r = compress(view, dir / "c.tamr", o);
        const auto said = [&](const char* what) {
            return std::count_if(messages.begin(), messages.end(), [&](const std::string& m) { return m.find(what) != std::string::npos; });
        };
        EXPECT_EQ(said("the plain search stops at trial 1"), stops ? 1 : 0);
        EXPECT_EQ(said("the plain search goes on"), stops ? 0 : 1);
        const StepTrial& kept = r.trials[r.kept];
        EXPECT_LE(kept.bits_per_voxel, o.bits_per_voxel);
        EXPECT_LE(8.0 * double(std::filesystem::file_size(dir / "c.tamr")) / double(v.numel()), o.bits_per_voxel);
        std::size_t plain = 0;
        for (const StepTrial& t : r.trials) {
            if (!std::isnan(t.max_error)) continue;
            ++plain;
            if (t.bits_per_voxel <= o.bits_per_voxel) EXPECT_LE(kept.rmse, t.rmse);
        }
        if (stops) {
            EXPECT_EQ(plain, 1u);
            EXPECT_EQ(kept.max_error, 0);  // lossless
            EXPECT_EQ(r.level0_rmse, 0);
        } else {
            EXPECT_GE(plain, 2u);
        }
    }
}

using test::noisy_body;  // support/noisy_ct.hpp: a CT's body of blobs with noise over exact air, 8-bit

// Without --brick the error-bounded mode also builds the model's other probe edges at the step
// walk's best step, and keeps the smallest file of all: never larger than the default edge's
// walk alone, which --brick gives without a probe.
TEST(Compress, TheErrorBoundedModesBrickProbeKeepsTheSmallestEdge) {
    test::TempDir dir;
    Tensor<float> v = blobs_volume(Shape{90, 80, 70}, 5);
    std::mt19937 rng(5);
    const std::vector<std::uint8_t> samples = noisy_body(v, rng, 2);
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, Dims3{90, 80, 70});
    for (const ModelType model : {ModelType::bricked, ModelType::global}) {
        const bool global = model == ModelType::global;
        CompressOptions o;
        o.model = model;
        o.max_error = 1;
        o.max_trials = 4;
        const CompressReport probed = compress(view, dir / "p.tamr", o);
        o.brick = global ? kCodedGlobalEdge : kCodedBrickEdge;
        const CompressReport fixed = compress(view, dir / "f.tamr", o);
        ASSERT_EQ(fixed.trials.size(), 4u);
        ASSERT_EQ(probed.trials.size(), 6u);  // the walk's 4 and two edges
        for (std::size_t i = 0; i < 4; ++i) EXPECT_EQ(probed.trials[i].bits_per_voxel, fixed.trials[i].bits_per_voxel) << i;
        for (const StepTrial& t : probed.trials) EXPECT_GE(t.bits_per_voxel, probed.trials[probed.kept].bits_per_voxel);
        EXPECT_EQ(probed.trials[4].step, probed.trials[5].step);
        EXPECT_LE(probed.file_bytes, fixed.file_bytes);
        const std::size_t edge = global ? probed.header.inner : probed.header.inner + 2 * probed.header.border;
        EXPECT_EQ(edge == (global ? kCodedGlobalEdge : kCodedBrickEdge), probed.kept < 4) << edge;
        const Tensor<float> back = Container::open(dir / "p.tamr").read();
        for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_LE(std::abs(back.data()[i] - float(samples[i])), 1.f) << i;
    }
}

// The coarser levels of an integer volume's bounded file (they have no residual) are capped at a
// step of 16 sample units whatever the bound up to 7 (docs/decisions.md, "Coarse levels of
// bounded files"): at the plateau step, where level 0's Tucker part is nothing, level 1 of max
// error 3 codes as much as that of max error 0, and is not mostly constant bricks.
TEST(Compress, ABoundedFilesCoarseLevelsDoNotCoarsenWithItsBound) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{90, 80, 70}, 5);
    std::mt19937 rng(5);
    const std::vector<std::uint8_t> samples = noisy_body(v, rng, 3);
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, Dims3{90, 80, 70});
    std::vector<double> level1_bytes;
    for (const double bound : {0.0, 3.0}) {
        CompressOptions o;
        o.max_error = bound;
        o.step = 4096;
        o.brick = 32;
        const auto path = dir / ("e" + std::to_string(int(bound)) + ".tamr");
        compress(view, path, o);
        const auto reader = ContainerReader::open(path);
        std::size_t bricks = 0, coded = 0;
        double bytes = 0;
        for (std::uint64_t n = 0; n < reader->brick_count(); ++n) {
            if (reader->octree().brick(n).level != 1) continue;
            ++bricks;
            if (reader->entry(n).is_constant()) continue;
            ++coded;
            bytes += double(reader->payload(n).size());
        }
        std::printf("max error %g: level 1 %zu of %zu bricks coded, %.0f bytes\n", bound, coded, bricks, bytes);
        EXPECT_GE(2 * coded, bricks) << "max error " << bound << ": level 1 mostly constant bricks";
        level1_bytes.push_back(bytes);
    }
    // The same cap: level 1 codes about as much at either bound (it is built from level 0's
    // decoded voxels, which differ by the bound).
    EXPECT_GT(level1_bytes[1], 0.8 * level1_bytes[0]);
    EXPECT_LT(level1_bytes[1], 1.25 * level1_bytes[0]);
}

// A bits/voxel target on noisy 8-bit data (a CT's body over exact air) also tries the
// error-bounded family and keeps the trial of the lowest error within the budget, bounded or not;
// on float data it tries none.
TEST(Compress, ABitsPerVoxelTargetKeepsTheErrorBoundedFileWhereItHoldsMore) {
    test::TempDir dir;
    Tensor<float> v = blobs_volume(Shape{60, 52, 40}, 5);
    std::mt19937 rng(3);
    std::normal_distribution<float> noise(0.f, 4.f);
    const std::vector<std::uint8_t> samples = noisy_body(v, rng);
    CompressOptions o;
    o.bits_per_voxel = 2;
    const Dims3 dims{60, 52, 40};
    const CompressReport r = compress(ArrayView::contiguous(samples.data(), DType::u8, dims), dir / "b.tamr", o);
    ASSERT_FALSE(std::isnan(r.max_error));  // the noise made the bounded file the better one here
    EXPECT_TRUE(r.target_met);
    EXPECT_EQ(r.trials[r.kept].max_error, r.max_error);
    EXPECT_LE(r.trials[r.kept].bits_per_voxel, 2.0);
    EXPECT_EQ(8.0 * double(std::filesystem::file_size(dir / "b.tamr")) / double(v.numel()), r.trials[r.kept].bits_per_voxel);
    std::size_t bounded = 0;
    for (const StepTrial& t : r.trials) {
        bounded += !std::isnan(t.max_error);
        if (t.bits_per_voxel <= 2.0) EXPECT_GE(t.rmse, r.level0_rmse);
    }
    EXPECT_GE(bounded, 2u);
    // No trial file is left beside the output.
    std::size_t files = 0;
    for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
    EXPECT_EQ(files, 1u);
    // What it wrote holds its bound.
    const Tensor<float> back = Container::open(dir / "b.tamr").read();
    for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_LE(std::abs(back.data()[i] - float(samples[i])), r.max_error) << i;
    // Float volumes, and integer ones whose plain file is more than 3 units off: no bounded trial.
    const Tensor<float> f = volume();
    const CompressReport plain = compress(ArrayView::contiguous(f.data(), DType::f32, kDims), dir / "f.tamr", o);
    EXPECT_TRUE(std::isnan(plain.max_error));
    for (const StepTrial& t : plain.trials) EXPECT_TRUE(std::isnan(t.max_error));
    std::vector<std::uint16_t> wide(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i) wide[i] = std::uint16_t(std::lround(20000 * v.data()[i] + 50 * noise(rng) + 1000));
    CompressOptions coarse;
    coarse.bits_per_voxel = 0.5;
    const CompressReport off = compress(ArrayView::contiguous(wide.data(), DType::u16, dims), dir / "w.tamr", coarse);
    ASSERT_GT(off.level0_rmse, 3.0);
    for (const StepTrial& t : off.trials) EXPECT_TRUE(std::isnan(t.max_error));
}

// A PSNR or RMSE target on the same data also tries the error-bounded family and keeps the
// smallest file within the constraint, bounded or not, even above the plain search's window;
// where the target's RMSE is more than 3 units it tries none.
TEST(Compress, AnErrorTargetKeepsTheSmallestFileWithinItBoundedOrNot) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{60, 52, 40}, 5);
    std::mt19937 rng(3);
    const std::vector<std::uint8_t> samples = noisy_body(v, rng);
    const Dims3 dims{60, 52, 40};
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, dims);
    for (const bool by_rmse : {false, true}) {
        CompressOptions o;
        if (by_rmse) o.rmse = 1.5;
        else o.psnr = 45;  // an RMSE of 255 · 10^(-45/20) = 1.43
        const double cap = by_rmse ? 1.5 : 255 * std::pow(10.0, -45.0 / 20);
        const CompressReport r = compress(view, dir / "e.tamr", o);
        ASSERT_FALSE(std::isnan(r.max_error)) << by_rmse;  // the noise made a bounded file the smaller one
        EXPECT_TRUE(r.target_met);
        EXPECT_LE(r.level0_rmse, cap);
        const double kept_bits = r.trials[r.kept].bits_per_voxel;
        EXPECT_EQ(8.0 * double(std::filesystem::file_size(dir / "e.tamr")) / double(v.numel()), kept_bits);
        std::size_t plain_within = 0, bounded = 0;
        for (std::size_t i = 0; i < r.trials.size(); ++i) {
            const StepTrial& t = r.trials[i];
            bounded += !std::isnan(t.max_error);
            if (t.rmse > cap) continue;
            plain_within += std::isnan(t.max_error);
            if (i != r.kept) EXPECT_GE(t.bits_per_voxel, kept_bits) << by_rmse << " trial " << i;
        }
        EXPECT_GE(plain_within, 1u);  // the plain search met the target too, in more bits
        EXPECT_GE(bounded, 3u);
        const Tensor<float> back = Container::open(dir / "e.tamr").read();
        double squared = 0;
        for (std::size_t i = 0; i < v.numel(); ++i) {
            const double d = double(back.data()[i]) - double(samples[i]);
            ASSERT_LE(std::abs(d), r.max_error) << i;
            squared += d * d;
        }
        EXPECT_NEAR(std::sqrt(squared / double(v.numel())), r.level0_rmse, 1e-6);
        std::size_t files = 0;
        for ([[maybe_unused]] const auto& entry : std::filesystem::directory_iterator(dir.path())) ++files;
        EXPECT_EQ(files, 1u);
    }
    CompressOptions loose;
    loose.rmse = 3.5;
    const CompressReport off = compress(view, dir / "o.tamr", loose);
    EXPECT_TRUE(std::isnan(off.max_error));
    for (const StepTrial& t : off.trials) EXPECT_TRUE(std::isnan(t.max_error));
}

// Mixed bounds: a target's bounded family tries a bound and one less brick by brick; the mixed
// file kept is within the target and better than the unmixed bounded files there (for a size,
// a lower error; for an error, a smaller file), and holds the larger bound everywhere.
TEST(Compress, MixedBoundsFillABudgetAndMeetAnErrorBetweenTwoBounds) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{90, 80, 70}, 5);
    std::mt19937 rng(11);
    const std::vector<std::uint8_t> samples = noisy_body(v, rng, 3);
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, Dims3{90, 80, 70});
    for (const auto& [model, by_size] :
         {std::pair{ModelType::bricked, true}, std::pair{ModelType::bricked, false}, std::pair{ModelType::global, false}}) {
        CompressOptions o;
        o.model = model;
        o.brick = model == ModelType::global ? 24 : 32;  // 36 and 48 level-0 bricks to mix
        if (by_size) o.bits_per_voxel = 2.0;
        else o.psnr = 51;
        const double cap = 255 * std::pow(10.0, -51.0 / 20);
        const CompressReport r = compress(view, dir / "m.tamr", o);
        const StepTrial& kept = r.trials[r.kept];
        ASSERT_FALSE(std::isnan(kept.finer_lambda)) << by_size;  // the mix was the best within the target
        EXPECT_TRUE(r.target_met);
        if (by_size) EXPECT_LE(kept.bits_per_voxel, 2.0);
        else EXPECT_LE(kept.rmse, cap);
        std::size_t mixed = 0;
        for (const StepTrial& t : r.trials) {
            mixed += !std::isnan(t.finer_lambda);
            const bool within = by_size ? t.bits_per_voxel <= 2.0 : t.rmse <= cap;
            if (!within || std::isnan(t.max_error) || !std::isnan(t.finer_lambda)) continue;
            if (by_size) EXPECT_LT(kept.rmse, t.rmse);
            else EXPECT_LT(kept.bits_per_voxel, t.bits_per_voxel);
        }
        // One or two at the chosen slope, and one for the trades only where the coarser bound's
        // file was built before the family asked builds for them (its step walk's).
        EXPECT_GE(mixed, 1u);
        EXPECT_LE(mixed, 3u);
        const Tensor<float> back = Container::open(dir / "m.tamr").read();
        double squared = 0, largest = 0;
        for (std::size_t i = 0; i < v.numel(); ++i) {
            const double d = std::abs(double(back.data()[i]) - double(samples[i]));
            squared += d * d, largest = std::max(largest, d);
        }
        EXPECT_LE(largest, r.max_error);
        EXPECT_NEAR(std::sqrt(squared / double(v.numel())), kept.rmse, 1e-6);
    }
}

// Targets finer than the finest step tamr codes (a coefficient's code would pass the coder's
// limit): on integer samples the error-bounded family's lossless file meets them (an error) or
// is the best within them (a size), and beats the plain file at the finest step; on float
// samples an error target is refused with what the finest step reaches. A size below the
// smallest file is refused too.
TEST(Compress, TargetsBeyondTheFinestStepAreLosslessOnIntegersAndClearlyRefusedOnFloats) {
    test::TempDir dir;
    const Tensor<float> v = volume();
    double lo = INFINITY, hi = -INFINITY;
    for (float x : v.values()) lo = std::min(lo, double(x)), hi = std::max(hi, double(x));
    std::vector<std::uint8_t> samples(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i) samples[i] = std::uint8_t(std::lround(255 * (v.data()[i] - lo) / (hi - lo)));
    const auto view = ArrayView::contiguous(samples.data(), DType::u8, kDims);
    for (const bool size : {false, true}) {
        CompressOptions o;
        if (size) o.bits_per_voxel = 40;  // more than any file of these 8-bit samples takes
        else o.psnr = 150;                // an RMSE of 8e-6 units
        const CompressReport r = compress(view, dir / "l.tamr", o);
        EXPECT_EQ(r.level0_rmse, 0.0) << size;
        EXPECT_EQ(r.max_error, 0.0) << size;
        EXPECT_TRUE(r.target_met) << size;
        for (const StepTrial& t : r.trials)
            if (std::isnan(t.max_error)) EXPECT_GT(t.bits_per_voxel, r.trials[r.kept].bits_per_voxel) << size;
        const Tensor<float> back = Container::open(dir / "l.tamr").read();
        for (std::size_t i = 0; i < v.numel(); ++i) ASSERT_EQ(back.data()[i], float(samples[i])) << i;
    }
    const auto refused = [&](const ArrayView& array, CompressOptions o, const std::string& name,
                             const std::string& why = "out of reach: the finest step") {
        try {
            compress(array, dir / name, o);
            ADD_FAILURE() << name << ": not refused";
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
        }
        EXPECT_FALSE(std::filesystem::exists(dir / name));
    };
    // A budget below the file of constant bricks (its header and index): the search stops at
    // once where coarser steps change nothing, before its 8 trials, and says so.
    CompressOptions tiny;
    tiny.bits_per_voxel = 1e-4;
    refused(view, tiny, "t.tamr", "out of reach: other steps change nothing");
    // Without the family the plain file at the finest step meets it: integer output rounds to
    // the samples there.
    CompressOptions plain;
    plain.psnr = 150;
    plain.try_error_bounded = false;
    const CompressReport p = compress(view, dir / "p.tamr", plain);
    EXPECT_TRUE(std::isnan(p.max_error));
    EXPECT_EQ(p.level0_rmse, 0.0);
    for (const StepTrial& t : p.trials)
        if (t.rmse == 0) EXPECT_GE(t.bits_per_voxel, p.trials[p.kept].bits_per_voxel);  // the smallest lossless one
    CompressOptions fine;
    fine.rmse = 1e-12;
    refused(ArrayView::contiguous(v.data(), DType::f32, kDims), fine, "f.tamr");
    fine.rmse = NAN;
    fine.psnr = 250;
    refused(ArrayView::contiguous(v.data(), DType::f32, kDims), fine, "f.tamr");
}

TEST(Compress, HugeFloatValuesAreRefused) {
    test::TempDir dir;
    std::vector<float> data(16 * 16 * 16, 1.f);
    data[7] = 1e31f;
    EXPECT_THROW(compress(ArrayView::contiguous(data.data(), DType::f32, {16, 16, 16}), dir / "h.tamr", {}), InvalidArgument);
    EXPECT_FALSE(std::filesystem::exists(dir / "h.tamr"));
}

}  // namespace
}  // namespace tamr
