// The out-of-core renderer: the GPU brick cache's replacement, GPU reconstruction against the
// CPU decoder for every quantization the payload knows, and converged, progressive and
// budget-limited frames against the ray caster over the volume the selection shows.
#include "tamr/render/volume_renderer.hpp"

#include <gtest/gtest.h>
#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <set>
#include <thread>

#include "support/gl_support.hpp"
#include "support/containers.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/render/brick_atlas.hpp"
#include "tamr/render/gl_raycaster.hpp"
#include "tamr/render/gpu_reconstruct.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

using test::difference;

TEST(SlotCache, ReplacesTheLeastRecentlyUsedAndNeverThisFramesSlots) {
    SlotCache c(3);
    c.begin_frame();
    const auto a = c.allocate(SlotCache::key(1, 4)), b = c.allocate(SlotCache::key(2, 4)), d = c.allocate(SlotCache::key(3, 4));
    ASSERT_TRUE(a && b && d);
    EXPECT_NE(*a, *b);
    EXPECT_NE(*b, *d);
    EXPECT_EQ(c.used(), 3u);
    // All three are this frame's: nothing can be given away.
    EXPECT_FALSE(c.allocate(SlotCache::key(4, 4)));
    c.begin_frame();
    c.touch(*a);  // 1 is recent, 2 the least recent
    const auto e = c.allocate(SlotCache::key(4, 4));
    ASSERT_TRUE(e);
    EXPECT_EQ(*e, *b);
    EXPECT_FALSE(c.find(SlotCache::key(2, 4)));
    EXPECT_EQ(c.find(SlotCache::key(4, 4)), e);
    const auto f = c.allocate(SlotCache::key(1, 8));  // evicts 3 (1 and 4 are this frame's)
    ASSERT_TRUE(f);
    EXPECT_EQ(*f, *d);
    // Brick 1 is there at ranks 4 and 8: the higher one stands in.
    EXPECT_EQ(c.find_node(1), f);
    EXPECT_FALSE(c.find_node(3));
    EXPECT_EQ(c.used_this_frame(), 3u);
    EXPECT_THROW(c.allocate(SlotCache::key(4, 4)), InvalidArgument);
    c.clear();
    EXPECT_EQ(c.used(), 0u);
    EXPECT_FALSE(c.find(SlotCache::key(1, 4)));
    EXPECT_THROW(SlotCache(0), InvalidArgument);
}

struct Container {
    test::TempDir dir;
    std::shared_ptr<const ContainerReader> reader;
};

std::unique_ptr<Container> model1(const std::string& scheme, bool lossless = false) {
    auto c = std::make_unique<Container>();
    BrickedBuildOptions b;
    b.inner = 12;
    b.border = 2;
    b.rank = 8;
    b.quantization = parse_quantization_scheme(scheme);
    b.payload.lossless = lossless;
    c->reader = test::build_container(c->dir, blobs_volume(Shape{40, 36, 30}, 3), b, "m1.tamr");
    return c;
}

// A coded (rate–distortion) model-1 container of the blobs, 16^3 bricks.
std::unique_ptr<Container> coded_model1(double step, const std::string& name, double max_error = -1) {
    auto c = std::make_unique<Container>();
    BrickedBuildOptions b;
    b.inner = 12;
    b.border = 2;
    b.step.step = step;
    b.max_error = max_error;
    c->reader = test::build_container(c->dir, blobs_volume(Shape{40, 36, 30}, 3), b, name);
    return c;
}

const Container& model2() {
    static const std::unique_ptr<Container> c = [] {
        auto m = std::make_unique<Container>();
        GlobalBuildOptions b;
        b.inner = 16;
        b.border = 3;
        b.rank = 8;
        b.lod_ranks = {2, 4, 6, 8};
        m->reader = test::build_container(m->dir, blobs_volume(Shape{70, 60, 50}, 6), b, "m2.tamr");
        return m;
    }();
    return *c;
}

// Reconstructs up to 12 non-constant bricks at rank k on the GPU and compares each slot with the
// CPU decoder's 16-bit output, and the reported range with the slot's.
void expect_gpu_matches_cpu(const ContainerReader& reader, std::size_t k, const std::string& what) {
    const std::size_t s = reader.octree().brick_size();
    BrickAtlas atlas(s, 16 * s * s * s * 2);
    GpuReconstructor gpu(reader);
    // Bricks with a floor first (the coded containers'), then every third with structure.
    std::vector<std::uint64_t> nodes;
    for (std::uint64_t n = 0; n < reader.brick_count() && nodes.size() < 6; ++n)
        if (reader.entry(n).floor.active) nodes.push_back(n);
    for (std::uint64_t n = 0; n < reader.brick_count() && nodes.size() < 12; n += 3)
        if (!reader.entry(n).is_constant() && !reader.entry(n).floor.active) nodes.push_back(n);
    ASSERT_GE(nodes.size(), 4u) << what;
    atlas.cache().begin_frame();
    std::vector<std::uint32_t> slots;
    for (const std::uint64_t n : nodes) {
        slots.push_back(*atlas.cache().allocate(SlotCache::key(n, std::uint32_t(k))));
        const BrickPayload p = BrickPayload::parse(reader.payload(n));
        gpu.add(n, p, k, slots.back());
    }
    EXPECT_GT(gpu.pending_bytes(), 0u);
    const auto results = gpu.run(atlas);
    ASSERT_EQ(results.size(), nodes.size());
    EXPECT_EQ(gpu.pending(), 0u);
    std::vector<std::uint16_t> want(s * s * s), got(s * s * s);
    for (std::size_t i = 0; i < nodes.size(); ++i) {
        decode_bricks(reader, std::span(&nodes[i], 1), k, std::span(want));
        const auto p = atlas.slot_position(slots[i]);
        glGetTextureSubImage(atlas.texture(), 0, GLint(p[0] * s), GLint(p[1] * s), GLint(p[2] * s), GLsizei(s), GLsizei(s), GLsizei(s),
                             GL_RED, GL_UNSIGNED_SHORT, GLsizei(2 * got.size()), got.data());
        int worst = 0;
        for (std::size_t v = 0; v < got.size(); ++v) worst = std::max(worst, std::abs(int(got[v]) - int(want[v])));
        EXPECT_LE(worst, 3) << what << " brick " << nodes[i];  // of 65535: float order only
        const auto [lo, hi] = std::minmax_element(got.begin(), got.end());
        EXPECT_EQ(results[i].slot, slots[i]);
        EXPECT_EQ(results[i].min, *lo) << what;
        EXPECT_EQ(results[i].max, *hi) << what;
        EXPECT_LT(*lo, *hi) << what;  // a brick with structure, not a constant
    }
}

TEST(GpuReconstruction, MatchesTheCpuDecoderForEveryQuantization) {
    REQUIRE_GL();
    for (const std::string scheme : {"U:16lin B:8logs+", "U:8lin B:12log", "U:32 B:32", "U:16lin B:16lin"}) {
        const auto c = model1(scheme);
        expect_gpu_matches_cpu(*c->reader, 0, scheme);
        expect_gpu_matches_cpu(*c->reader, 3, scheme + " at rank 3");
    }
    const auto packed = model1("U:16lin B:8logs+", true);
    expect_gpu_matches_cpu(*packed->reader, 5, "zstd stage");
}

TEST(GpuReconstruction, MatchesTheCpuDecoderForCodedPayloadsOfBothModels) {
    // The rate–distortion payloads: ranks differ per brick and mode, cores on full-rank bases.
    REQUIRE_GL();
    const auto coded = coded_model1(0.01, "coded1.tamr");
    const Container& bricked = *coded;
    ASSERT_EQ(bricked.reader->header().quantization.core, CoreQuantization::coded);
    // The floors (docs/decisions.md, "Brick floors") are applied by both.
    const auto floors = [](const ContainerReader& r) {
        std::size_t count = 0;
        for (std::uint64_t n = 0; n < r.brick_count(); ++n) count += r.entry(n).floor.active;
        return count;
    };
    EXPECT_GT(floors(*bricked.reader), 0u);
    expect_gpu_matches_cpu(*bricked.reader, 0, "coded model 1");
    expect_gpu_matches_cpu(*bricked.reader, 3, "coded model 1 at rank 3");
    Container global;
    GlobalBuildOptions g;
    g.inner = 16;
    g.border = 2;
    g.rank = 20;
    g.lod_ranks = {4, 8, 20};
    g.step.step = 0.01;
    global.reader = test::build_container(global.dir, blobs_volume(Shape{50, 40, 36}, 6), g, "coded2.tamr");
    EXPECT_GT(floors(*global.reader), 0u);
    expect_gpu_matches_cpu(*global.reader, 0, "coded model 2");
    expect_gpu_matches_cpu(*global.reader, 4, "coded model 2 at rank 4");
}

TEST(GpuReconstruction, MatchesTheCpuDecoderOnGlobalBases) {
    REQUIRE_GL();
    expect_gpu_matches_cpu(*model2().reader, 0, "model 2");
    expect_gpu_matches_cpu(*model2().reader, 4, "model 2 at rank 4");
}

RenderSettings view() {
    RenderSettings s;
    s.width = 80;
    s.height = 64;
    s.tf = TransferFunction::preset("hot");
    s.camera = Camera::parse("35,25,2.0");
    return s;
}

// The ray caster over the volume a selection shows (compose_lod), normalized as the atlas is.
Image reference(const ContainerReader& reader, const std::vector<LodChoice>& choices, const RenderSettings& s) {
    Tensor<float> v = compose_lod(reader, choices);
    const auto& r = reader.header().range;
    for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = std::clamp(float((v.data()[i] - r.min) / (r.max - r.min)), 0.f, 1.f);
    GlRaycaster gl(*test::gl_context());
    gl.upload(v.view(), reader.header().spacing);
    return gl.render(s);
}

double mean_lod_error(const ContainerReader& r, std::size_t rank_index) {
    double sum = 0;
    for (std::uint64_t n = 0; n < r.brick_count(); ++n) sum += r.entry(n).lod_errors[rank_index];
    return sum / double(r.brick_count());
}

TEST(VolumeRenderer, AConvergedFrameShowsTheSelectedVolumeInEveryMode) {
    REQUIRE_GL();
    const ContainerReader& r = *model2().reader;
    LodOptions lod;
    lod.feature_scale = mean_lod_error(r, 1);
    VolumeRendererOptions gpu_upload;
    gpu_upload.upload = UploadPath::gpu;
    VolumeRenderer renderer(*test::gl_context(), model2().reader, gpu_upload);
    EXPECT_EQ(renderer.upload_path(), UploadPath::gpu);
    for (const RenderMode mode : {RenderMode::dvr, RenderMode::mip, RenderMode::iso, RenderMode::normals}) {
        RenderSettings s = view();
        s.mode = mode;
        s.iso = 0.35f;
        const Image got = renderer.render(s, lod);
        const FrameStats& st = renderer.stats();
        EXPECT_TRUE(st.converged);
        EXPECT_EQ(st.missing, 0u);
        EXPECT_EQ(st.rendered, st.wanted);
        std::set<std::uint32_t> levels;
        for (const LodChoice& c : renderer.selection()) levels.insert(c.brick.level);
        EXPECT_GE(levels.size(), 2u) << "the test wants a selection across levels";
        const Image want = reference(r, renderer.selection(), s);
        const auto d = difference(got, want);
        // Sampling each brick at its level instead of the composed full-resolution volume moves
        // values a little near coarse-cell edges; a seam, a wrong level or slot would not be small.
        EXPECT_LT(d.mean, 1.0) << render_mode_name(mode);
        EXPECT_LT(d.share_above, 0.02) << render_mode_name(mode);
        EXPECT_GT(want.coverage(), 0.2) << render_mode_name(mode);
    }
}

TEST(VolumeRenderer, TheCpuAndGpuUploadPathsGiveTheSameImage) {
    REQUIRE_GL();
    LodOptions lod;
    lod.feature_scale = mean_lod_error(*model2().reader, 2);
    VolumeRendererOptions cpu_options, gpu_options;
    cpu_options.upload = UploadPath::cpu;
    gpu_options.upload = UploadPath::gpu;
    VolumeRenderer gpu(*test::gl_context(), model2().reader, gpu_options), cpu(*test::gl_context(), model2().reader, cpu_options);
    const Image a = gpu.render(view(), lod), b = cpu.render(view(), lod);
    EXPECT_LT(difference(a, b).mean, 0.1);
    EXPECT_LE(difference(a, b).worst, 2.0);
    EXPECT_GT(a.coverage(), 0.2);
    EXPECT_EQ(gpu.stats().decoded, cpu.stats().decoded);
    EXPECT_GT(gpu.stats().uploaded_bytes, 0u);
    // The coefficients are smaller than the voxels they make.
    EXPECT_LT(gpu.stats().uploaded_bytes, cpu.stats().uploaded_bytes);
}

TEST(VolumeRenderer, InteractiveFramesRefineToTheConvergedImage) {
    REQUIRE_GL();
    LodOptions lod;
    lod.feature_scale = 0;  // every brick at the finest level: many to stream
    VolumeRendererOptions o;
    o.bricks_per_frame = 3;
    VolumeRenderer progressive(*test::gl_context(), model2().reader, o);
    progressive.render(view(), lod, false);
    const FrameStats first = progressive.stats();
    EXPECT_FALSE(first.converged);
    EXPECT_GT(first.missing, 0u);
    EXPECT_LE(first.decoded, 3u);
    EXPECT_GE(first.rendered, 1u);  // the root, waited for, stands in for everything
    const Image first_image = progressive.render(view(), lod, false);
    EXPECT_GT(first_image.coverage(), 0.2);
    Image last;
    std::size_t frames = 1;
    for (; frames < 2000 && !progressive.converged(); ++frames) {
        last = progressive.render(view(), lod, false);
        EXPECT_LE(progressive.stats().decoded, 3u);
        if (progressive.stats().decoded == 0) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    ASSERT_TRUE(progressive.converged());
    EXPECT_GT(frames, first.wanted / 4);  // three a frame: it took many frames
    VolumeRenderer direct(*test::gl_context(), model2().reader);
    const Image want = direct.render(view(), lod, true);
    EXPECT_LT(difference(last, want).mean, 0.05);
    // A second converged frame of the same view finds every brick resident.
    direct.render(view(), lod, true);
    EXPECT_EQ(direct.stats().decoded, 0u);
    EXPECT_EQ(direct.stats().missing, 0u);
}

TEST(VolumeRenderer, AGpuBudgetBelowTheSelectionCoarsensIt) {
    REQUIRE_GL();
    const ContainerReader& r = *model2().reader;
    const std::size_t s = r.octree().brick_size();
    LodOptions lod;
    lod.feature_scale = 0;
    VolumeRendererOptions small;
    small.gpu_budget_bytes = 5 * s * s * s * 2;
    VolumeRenderer renderer(*test::gl_context(), model2().reader, small);
    EXPECT_EQ(renderer.slots(), 5u);
    const Image image = renderer.render(view(), lod);
    EXPECT_LE(renderer.selection().size(), 5u);
    EXPECT_TRUE(renderer.stats().converged);
    EXPECT_EQ(renderer.stats().cache_slots, 5u);
    EXPECT_GT(image.coverage(), 0.2);
    // The view moves: the new bricks replace the old ones in the five slots.
    RenderSettings turned = view();
    turned.camera.azimuth_deg += 90;
    renderer.render(turned, lod);
    EXPECT_TRUE(renderer.stats().converged);
    EXPECT_LE(renderer.stats().cache_used, 5u);
    VolumeRendererOptions none;
    none.gpu_budget_bytes = s * s * s;  // half a brick
    EXPECT_THROW(VolumeRenderer(*test::gl_context(), model2().reader, none), InvalidArgument);
}

TEST(VolumeRenderer, Model1AtOneLevelShowsTheExtractedLevel) {
    REQUIRE_GL();
    const auto c = model1("U:16lin B:8logs+");
    const ContainerReader& r = *c->reader;
    for (const std::size_t level : {std::size_t{0}, std::size_t{1}}) {
        LodOptions lod;
        lod.by = LodOptions::By::level;
        lod.level = level;
        lod.rank = 6;
        VolumeRenderer renderer(*test::gl_context(), c->reader);
        // MIP: dvr's opacity is per step of a full-resolution voxel in the atlas renderer at every
        // level (the image keeps its density as the level changes), per level voxel over one level.
        RenderSettings s = view();
        s.mode = RenderMode::mip;
        const Image got = renderer.render(s, lod);
        for (const LodChoice& ch : renderer.selection()) {
            EXPECT_EQ(ch.brick.level, level);
            EXPECT_EQ(ch.rank, 6u);
        }
        // Level 1 through the page table against that level extracted, ray cast over its own grid.
        Tensor<float> v = extract_region(r, ExtractRequest{level, 6, {}});
        const auto& range = r.header().range;
        for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = std::clamp(float((v.data()[i] - range.min) / (range.max - range.min)), 0.f, 1.f);
        GlRaycaster gl(*test::gl_context());
        std::array<double, 3> spacing = r.header().spacing;
        for (double& sp : spacing) sp *= double(1 << level);
        gl.upload(v.view(), spacing);
        const Image want = gl.render(s);
        EXPECT_LT(difference(got, want).mean, 1.0) << "level " << level;
        EXPECT_LT(difference(got, want).share_above, 0.02) << "level " << level;
        EXPECT_GT(got.coverage(), 0.2);
    }
    LodOptions by_error;
    by_error.feature_scale = 1;
    VolumeRenderer renderer(*test::gl_context(), c->reader);
    EXPECT_THROW(renderer.render(view(), by_error), InvalidArgument);  // model 1 has no LOD errors
}

// A coded brick's border rows are fitted, not decomposed, so its own border only approximates
// its neighbours; with the aprons stitched from resident neighbours, a frame of level 0 is the
// ray cast of the extracted level on both upload paths, faces included.
TEST(VolumeRenderer, StitchedApronsMakeCodedBricksSeamless) {
    REQUIRE_GL();
    const auto coded = coded_model1(0.002, "coded.tamr");
    const Container& c = *coded;
    const ContainerReader& r = *c.reader;
    ASSERT_GT(r.octree().brick_count(0), 20u);
    LodOptions lod;
    lod.by = LodOptions::By::level;
    lod.level = 0;
    Tensor<float> v = extract_region(r, ExtractRequest{0, 0, {}});
    const auto& range = r.header().range;
    for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = std::clamp(float((v.data()[i] - range.min) / (range.max - range.min)), 0.f, 1.f);
    GlRaycaster gl(*test::gl_context());
    gl.upload(v.view(), r.header().spacing);
    for (const RenderMode mode : {RenderMode::dvr, RenderMode::iso}) {
        RenderSettings s = view();
        s.mode = mode;
        s.iso = 0.35f;
        const Image want = gl.render(s);
        EXPECT_GT(want.coverage(), 0.2);
        for (const UploadPath path : {UploadPath::cpu, UploadPath::gpu}) {
            VolumeRendererOptions o;
            o.upload = path;
            VolumeRenderer renderer(*test::gl_context(), c.reader, o);
            const Image got = renderer.render(s, lod);
            EXPECT_TRUE(renderer.stats().converged);
            const auto d = difference(got, want);
            // Unstitched, the fitted borders showed: mean 0.10 and worst 8 (dvr), 0.88 and 255 (iso).
            EXPECT_LT(d.mean, 0.02) << render_mode_name(mode) << " path " << int(path);
            EXPECT_LE(d.worst, 2.0) << render_mode_name(mode) << " path " << int(path);
        }
    }
}

// The error-bounded mode's residuals are decoded voxel by voxel on the CPU; the GPU reconstructs
// the Tucker part alone. So on the GPU path a bounded brick at full rank is uploaded as voxels,
// and both paths show level 0 as extraction writes it (residuals applied), not the far coarser
// Tucker part its core step gives.
TEST(VolumeRenderer, BoundedBricksShowTheirResidualOnBothPaths) {
    REQUIRE_GL();
    const auto bounded = coded_model1(0.08, "bounded.tamr", 0.002);
    const ContainerReader& r = *bounded->reader;
    LodOptions lod;
    lod.by = LodOptions::By::level;
    lod.level = 0;
    const auto ray_cast = [&](const ContainerReader& from, const RenderSettings& s) {
        Tensor<float> v = extract_region(from, ExtractRequest{0, 0, {}});
        const auto& range = r.header().range;
        for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = std::clamp(float((v.data()[i] - range.min) / (range.max - range.min)), 0.f, 1.f);
        GlRaycaster gl(*test::gl_context());
        gl.upload(v.view(), r.header().spacing);
        return gl.render(s);
    };
    RenderSettings s = view();
    s.mode = RenderMode::mip;
    const Image want = ray_cast(r, s);
    EXPECT_GT(want.coverage(), 0.2);
    // What the Tucker part alone shows (the same step without a bound) is visibly another image.
    const auto tucker = coded_model1(0.08, "tucker.tamr");
    EXPECT_GT(difference(ray_cast(*tucker->reader, s), want).mean, 0.2);
    for (const UploadPath path : {UploadPath::cpu, UploadPath::gpu}) {
        VolumeRendererOptions o;
        o.upload = path;
        VolumeRenderer renderer(*test::gl_context(), bounded->reader, o);
        const Image got = renderer.render(s, lod);
        EXPECT_TRUE(renderer.stats().converged);
        const auto d = difference(got, want);
        EXPECT_LT(d.mean, 0.02) << "path " << int(path);
        EXPECT_LE(d.worst, 2.0) << "path " << int(path);
    }
}

}  // namespace
}  // namespace tamr
