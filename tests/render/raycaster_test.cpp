// The GL ray caster against the CPU reference (on Mesa llvmpipe in CI), rank convergence of the
// image, every mode non-trivial, and a clear error without GL.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <optional>

#include "support/gl_support.hpp"
#include "support/containers.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/render/cpu_raycaster.hpp"
#include "tamr/render/gl_raycaster.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

Tensor<float> normalized(Tensor<float> v) {
    float lo = v.data()[0], hi = lo;
    for (std::size_t i = 0; i < v.numel(); ++i) lo = std::min(lo, v.data()[i]), hi = std::max(hi, v.data()[i]);
    for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = (v.data()[i] - lo) / (hi - lo);
    return v;
}

using test::Difference;
using test::difference;
GlContext* context() { return test::gl_context(); }

RenderSettings small(RenderMode mode) {
    RenderSettings s;
    s.width = 72;
    s.height = 60;
    s.mode = mode;
    s.iso = 0.35f;
    s.tf = TransferFunction::preset("hot");
    return s;
}

TEST(GlRaycaster, MatchesTheCpuReferenceInEveryMode) {
    REQUIRE_GL();
    const Tensor<float> v = normalized(blobs_volume(Shape{40, 36, 30}, 3));
    const std::array<double, 3> spacing{1, 1, 1.5};
    GlRaycaster gpu(*context());
    gpu.upload(v.view(), spacing);
    for (const RenderMode mode : {RenderMode::dvr, RenderMode::mip, RenderMode::iso, RenderMode::normals}) {
        const RenderSettings s = small(mode);
        const Image want = render_cpu(v.view(), spacing, s);
        const Image got = gpu.render(s);
        ASSERT_EQ(got.rgba.size(), want.rgba.size());
        const Difference d = difference(got, want);
        // Texture filtering and float order differ a little; a wrong ray, step or blend would not.
        EXPECT_LT(d.mean, 1.0) << render_mode_name(mode);
        EXPECT_LT(d.share_above, 0.01) << render_mode_name(mode);
        EXPECT_GT(want.coverage(), 0.2) << render_mode_name(mode);
    }
}

TEST(GlRaycaster, ShadedDvrMatchesTheReferenceAndShades) {
    REQUIRE_GL();
    const Tensor<float> v = normalized(blobs_volume(Shape{40, 36, 30}, 3));
    GlRaycaster gpu(*context());
    gpu.upload(v.view(), {1, 1, 1});
    RenderSettings s = small(RenderMode::dvr);
    s.shading = true;
    const Image want = render_cpu(v.view(), {1, 1, 1}, s);
    const Difference d = difference(gpu.render(s), want);
    EXPECT_LT(d.mean, 1.0);
    EXPECT_LT(d.share_above, 0.01);
    s.shading = false;
    const Image flat = render_cpu(v.view(), {1, 1, 1}, s);
    EXPECT_GT(difference(want, flat).mean, 2.0);  // the shading shows
    // It only darkens (the factor is at most 1) and leaves the opacity alone.
    std::size_t brighter = 0, other_alpha = 0;
    for (std::size_t i = 0; i < want.rgba.size(); i += 4) {
        brighter += want.rgba[i] > flat.rgba[i] + 1;
        other_alpha += want.rgba[i + 3] != flat.rgba[i + 3];
    }
    EXPECT_EQ(brighter, 0u);
    EXPECT_EQ(other_alpha, 0u);
}

TEST(GlRaycaster, ClipBoxAndPlaneCutTheSameWayOnBothPaths) {
    REQUIRE_GL();
    const Tensor<float> v = normalized(blobs_volume(Shape{40, 36, 30}, 3));
    GlRaycaster gpu(*context());
    gpu.upload(v.view(), {1, 1, 1});
    RenderSettings whole = small(RenderMode::iso);
    RenderSettings cut = whole;
    cut.clip_box = RenderSettings::parse_clip_box("0,0,0,0.5,1,1");
    cut.clip_plane = RenderSettings::parse_clip_plane("0,0,1,0.6");
    const Image want = render_cpu(v.view(), {1, 1, 1}, cut);
    const Image got = gpu.render(cut);
    EXPECT_LT(difference(got, want).mean, 1.0);
    EXPECT_LT(difference(got, want).share_above, 0.01);
    // Half the box and part of the depth gone: less is drawn, and the picture changes.
    const Image full = render_cpu(v.view(), {1, 1, 1}, whole);
    EXPECT_LT(want.coverage(), full.coverage());
    EXPECT_GT(difference(want, full).mean, 2.0);
    EXPECT_THROW(RenderSettings::parse_clip_box("0,0,0,1,1"), InvalidArgument);
    EXPECT_THROW(RenderSettings::parse_clip_box("0.6,0,0,0.5,1,1"), InvalidArgument);
    EXPECT_THROW(RenderSettings::parse_clip_plane("0,0,0,1"), InvalidArgument);
}

TEST(GlRaycaster, EmptySpaceSkippingLeavesTheImageAsItIs) {
    REQUIRE_GL();
    // A transfer function transparent below 0.45: most 8^3 blocks of the blobs are empty.
    const Tensor<float> v = normalized(blobs_volume(Shape{64, 56, 48}, 5));
    GlRaycaster gpu(*context());
    gpu.upload(v.view(), {1, 1, 1});
    RenderSettings s = small(RenderMode::dvr);
    for (std::size_t i = 0; i < s.tf.table.size(); ++i)
        if (i < 115) s.tf.table[i][3] = 0;
    const Image skipped = gpu.render(s);
    s.empty_space_skipping = false;
    const Image full = gpu.render(s);
    EXPECT_EQ(skipped.rgba, full.rgba);  // the skipped samples add exactly nothing
    EXPECT_GT(full.coverage(), 0.05);
    const Difference d = difference(skipped, render_cpu(v.view(), {1, 1, 1}, s));
    EXPECT_LT(d.mean, 1.0);
    EXPECT_LT(d.share_above, 0.01);
}

TEST(GlRaycaster, EveryModeRendersSomethingAndTheModesDiffer) {
    REQUIRE_GL();
    const Tensor<float> v = normalized(make_dental_source({48, 48, 48})->read_all());
    GlRaycaster gpu(*context());
    gpu.upload(v.view(), {1, 1, 1});
    std::vector<Image> images;
    for (const RenderMode mode : {RenderMode::dvr, RenderMode::mip, RenderMode::iso, RenderMode::normals}) {
        images.push_back(gpu.render(small(mode)));
        EXPECT_GT(images.back().coverage(), 0.2) << render_mode_name(mode);
        EXPECT_GT(gpu.last_render_ms(), 0.0);
    }
    for (std::size_t a = 0; a < images.size(); ++a)
        for (std::size_t b = a + 1; b < images.size(); ++b) EXPECT_GT(difference(images[a], images[b]).mean, 2.0) << a << " " << b;
    // The camera moves the picture.
    RenderSettings turned = small(RenderMode::dvr);
    turned.camera.azimuth_deg += 60;
    EXPECT_GT(difference(gpu.render(turned), images[0]).mean, 1.0);
}

TEST(GlRaycaster, TheImageApproachesFullRankAsTheRankGrows) {
    REQUIRE_GL();
    test::TempDir dir;
    BrickedBuildOptions b;
    b.rank = 12;
    const auto reader = test::build_container(dir, blobs_volume(Shape{40, 40, 40}, 7), b);
    GlRaycaster gpu(*context());
    const auto image_at = [&](std::size_t k) {
        Tensor<float> level = extract_region(*reader, ExtractRequest{0, k, {}});
        const double lo = reader->header().range.min, hi = reader->header().range.max;
        for (std::size_t i = 0; i < level.numel(); ++i) level.data()[i] = float((level.data()[i] - lo) / (hi - lo));
        gpu.upload(level.view(), {1, 1, 1});
        return gpu.render(small(RenderMode::dvr));
    };
    const Image full = image_at(12);
    double previous = 1e9;
    for (const std::size_t k : {2u, 4u, 8u}) {
        const double d = difference(image_at(k), full).mean;
        EXPECT_LT(d, previous) << "rank " << k;
        previous = d;
    }
    EXPECT_GT(previous, 0.0);
}

TEST(GlContext, WithoutAUsablePlatformTheErrorSaysWhatIsMissing) {
    const char* before = std::getenv("EGL_PLATFORM");
    const std::string saved = before ? before : "";
    setenv("EGL_PLATFORM", "no-such-platform", 1);
    try {
        GlContext::create_headless();
        ADD_FAILURE() << "a context on a platform that does not exist";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find("no EGL display"), std::string::npos) << e.what();
    }
    if (before) setenv("EGL_PLATFORM", saved.c_str(), 1);
    else unsetenv("EGL_PLATFORM");
}

TEST(RenderTypes, CamerasModesAndTransferFunctionsParseOrSayWhy) {
    const Camera c = Camera::parse("45,10,3");
    EXPECT_EQ(c.azimuth_deg, 45);
    EXPECT_EQ(c.distance, 3);
    EXPECT_THROW(Camera::parse("45,10"), InvalidArgument);
    EXPECT_THROW(Camera::parse("45,95,3"), InvalidArgument);
    EXPECT_EQ(parse_render_mode("mip"), RenderMode::mip);
    EXPECT_THROW(parse_render_mode("xray"), InvalidArgument);
    const TransferFunction tf = TransferFunction::preset("grey");
    EXPECT_FLOAT_EQ(tf.at(1.f)[0], 1.f);
    EXPECT_NEAR(tf.at(0.5f)[0], 0.5f, 1e-3);
    EXPECT_THROW(TransferFunction::preset("rainbow"), InvalidArgument);
    // The frame: the eye sits at the distance, the basis is orthonormal.
    RenderSettings s;
    const RayFrame f = ray_frame(s, {10, 20, 40}, {1, 1, 1});
    EXPECT_NEAR(std::sqrt(f.eye[0] * f.eye[0] + f.eye[1] * f.eye[1] + f.eye[2] * f.eye[2]), s.camera.distance, 1e-5);
    EXPECT_NEAR(f.right[0] * f.forward[0] + f.right[1] * f.forward[1] + f.right[2] * f.forward[2], 0, 1e-6);
    EXPECT_FLOAT_EQ(f.half_extent[2], 0.5f);
    EXPECT_FLOAT_EQ(f.half_extent[0], 0.125f);
}

}  // namespace
}  // namespace tamr

namespace tamr {
namespace {

TEST(Preintegration, SegmentsSeeWhatTheirEndPointsMiss) {
    // Transparent except a narrow opaque band around 0.5.
    TransferFunction tf = TransferFunction::preset("grey");
    for (std::size_t i = 0; i < tf.table.size(); ++i) tf.table[i][3] = (i >= 126 && i <= 129) ? 0.9f : 0.f;
    const PreintegratedTable t = PreintegratedTable::build(tf, 0.5f);
    EXPECT_EQ(tf.at(0.3f)[3], 0.f);
    EXPECT_EQ(tf.at(0.7f)[3], 0.f);
    const float across = t.at(0.3f, 0.7f)[3];
    EXPECT_GT(across, 0.02f);                          // the band between the samples counts
    EXPECT_NEAR(t.at(0.7f, 0.3f)[3], across, 1e-6f);   // no direction without self-attenuation
    EXPECT_LT(t.at(0.3f, 0.45f)[3], 1e-6f);            // a segment short of it does not
    EXPECT_LT(t.at(0.1f, 0.9f)[3], across);            // the same band over a longer value span: thinner
    // At front == back: the entry with the step's opacity correction.
    for (const std::size_t i : {std::size_t{0}, std::size_t{127}, std::size_t{128}, std::size_t{200}}) {
        const float v = float(i) / 255.f;
        EXPECT_NEAR(t.at(v, v)[3], 1 - std::pow(1 - std::min(tf.at(v)[3], 0.9999f), 0.5f), 1e-4f) << i;
    }
    // On a ramp sampled two voxels apart the band falls between samples: post-classification
    // loses it, preintegration shows it.
    Tensor<float> ramp(Shape{32, 32, 32});
    for (std::size_t z = 0; z < 32; ++z)
        for (std::size_t y = 0; y < 32; ++y)
            for (std::size_t x = 0; x < 32; ++x) ramp(x, y, z) = float(x) / 31.f;
    RenderSettings s;
    s.width = s.height = 32;
    s.tf = tf;
    s.camera = Camera::parse("90,0,2.5");  // looking along x, through the ramp
    s.samples_per_voxel = 0.37;
    s.preintegrated = false;
    const double plain = render_cpu(ramp.view(), {1, 1, 1}, s).coverage();
    s.preintegrated = true;
    const Image with = render_cpu(ramp.view(), {1, 1, 1}, s);
    EXPECT_GT(with.coverage(), 0.3);
    EXPECT_GT(with.coverage(), 2 * plain);
    if (context()) {
        GlRaycaster gpu(*context());
        gpu.upload(ramp.view(), {1, 1, 1});
        const auto d = difference(gpu.render(s), with);
        EXPECT_LT(d.mean, 1.0);
    }
}

}  // namespace
}  // namespace tamr
