#include "tamr/render/cpu_raycaster.hpp"

#include <algorithm>
#include <cmath>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

namespace {

using Vec = std::array<float, 3>;

struct Sampler {
    TensorView<const float> v;
    Vec half;
    // Trilinear at box point p: texel centres at (i + 1/2) / n, clamped to the edge.
    float operator()(const Vec& p) const {
        float w[3];
        std::size_t i0[3], i1[3];
        for (std::size_t n = 0; n < 3; ++n) {
            const float dim = float(v.dim(n));
            const float x = std::clamp((p[n] + half[n]) / (2 * half[n]) * dim - 0.5f, 0.f, dim - 1);
            const float f = std::floor(x);
            i0[n] = static_cast<std::size_t>(f);
            i1[n] = std::min(i0[n] + 1, v.dim(n) - 1);
            w[n] = x - f;
        }
        const auto at = [&](std::size_t a, std::size_t b, std::size_t c) { return v(a, b, c); };
        const float c00 = at(i0[0], i0[1], i0[2]) + w[0] * (at(i1[0], i0[1], i0[2]) - at(i0[0], i0[1], i0[2]));
        const float c10 = at(i0[0], i1[1], i0[2]) + w[0] * (at(i1[0], i1[1], i0[2]) - at(i0[0], i1[1], i0[2]));
        const float c01 = at(i0[0], i0[1], i1[2]) + w[0] * (at(i1[0], i0[1], i1[2]) - at(i0[0], i0[1], i1[2]));
        const float c11 = at(i0[0], i1[1], i1[2]) + w[0] * (at(i1[0], i1[1], i1[2]) - at(i0[0], i1[1], i1[2]));
        const float c0 = c00 + w[1] * (c10 - c00), c1 = c01 + w[1] * (c11 - c01);
        return c0 + w[2] * (c1 - c0);
    }
};

std::uint8_t to_byte(float x) { return static_cast<std::uint8_t>(std::clamp(x, 0.f, 1.f) * 255.f + 0.5f); }

}  // namespace

Image render_cpu(TensorView<const float> volume, const std::array<double, 3>& spacing, const RenderSettings& s) {
    if (volume.order() != 3) throw InvalidArgument("render: an order-3 volume");
    const RayFrame f = ray_frame(s, {volume.dim(0), volume.dim(1), volume.dim(2)}, spacing);
    const Sampler sample{volume, f.half_extent};
    const bool preintegrated = s.mode == RenderMode::dvr && s.preintegrated;
    const PreintegratedTable table = preintegrated ? PreintegratedTable::build(s.tf, f.step_scale) : PreintegratedTable{};
    Image image{s.width, s.height, std::vector<std::uint8_t>(4 * s.width * s.height, 0)};
    default_thread_pool().parallel_for(s.height, [&](std::size_t y) {
        for (std::size_t x = 0; x < s.width; ++x) {
            const float px = (float(x) + 0.5f) / float(s.width) * 2 - 1, py = 1 - (float(y) + 0.5f) / float(s.height) * 2;
            Vec d;
            for (std::size_t n = 0; n < 3; ++n) d[n] = f.forward[n] + px * f.tan_half * f.aspect * f.right[n] + py * f.tan_half * f.up[n];
            const float dl = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (float& c : d) c /= dl;
            const auto [t0, t1] = ray_interval(f, s, d);
            if (!(t1 > t0)) continue;
            float rgba[4] = {0, 0, 0, 0};
            const auto point = [&](float t) { return Vec{f.eye[0] + t * d[0], f.eye[1] + t * d[1], f.eye[2] + t * d[2]}; };
            const auto gradient = [&](const Vec& p) {
                Vec g;
                for (std::size_t n = 0; n < 3; ++n) {
                    Vec a = p, b = p;
                    const float h = 2 * f.half_extent[n] / float(volume.dim(n));  // one voxel
                    a[n] += h, b[n] -= h;
                    g[n] = sample(a) - sample(b);
                }
                return g;
            };
            const auto hit_shading = [&](float t_hit, bool as_normal) {
                const Vec g = gradient(point(t_hit));
                const float gl = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
                Vec nrm{0, 0, 0};
                if (gl > 0) nrm = {-g[0] / gl, -g[1] / gl, -g[2] / gl};
                if (as_normal) {
                    for (std::size_t c = 0; c < 3; ++c) rgba[c] = 0.5f + 0.5f * nrm[c];
                } else {
                    const float lambert = std::max(0.f, -(nrm[0] * d[0] + nrm[1] * d[1] + nrm[2] * d[2]));
                    const float shade = 0.2f + 0.8f * lambert;
                    rgba[0] = shade * 0.95f, rgba[1] = shade * 0.9f, rgba[2] = shade * 0.8f;
                }
                rgba[3] = 1;
            };
            float previous = 0;
            // A counted loop: t0 + k dt can stop advancing in float (a far eye), so the sample
            // count is fixed before the first sample.
            const double steps = std::ceil((double(t1) - double(t0)) / double(f.dt));
            if (!(steps < 1e7)) throw InvalidArgument("render: a ray of more than 1e7 samples (camera too far or step too small)");
            for (std::size_t k = 0; k < static_cast<std::size_t>(steps); ++k) {
                const float t = t0 + (float(k) + 0.5f) * f.dt;
                if (t >= t1) break;
                const float v = sample(point(t));
                if (s.mode == RenderMode::dvr) {
                    // The segment from the previous sample (the first: from itself) to this one.
                    const auto c = preintegrated ? table.at(k == 0 ? v : previous, v) : s.tf.at(v);
                    const float a = preintegrated ? c[3] : 1 - std::pow(1 - std::min(c[3], 0.9999f), f.step_scale);
                    float shade = 1;
                    if (s.shading && a > 0) {  // two-sided Lambert, 0.3 ambient (dvr_shade in the shader)
                        const Vec g = gradient(point(t));
                        const float gl = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
                        if (gl > 0) shade = 0.3f + 0.7f * std::abs((g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) / gl);
                    }
                    for (std::size_t ch = 0; ch < 3; ++ch) rgba[ch] += (1 - rgba[3]) * a * shade * c[ch];
                    rgba[3] += (1 - rgba[3]) * a;
                    if (rgba[3] >= s.termination) break;
                } else if (s.mode == RenderMode::mip) {
                    rgba[0] = std::max(rgba[0], v);
                } else if (v >= s.iso) {
                    // First hit, refined linearly between this sample and the previous one.
                    const float t_hit = k == 0 ? t : t - f.dt * (v - s.iso) / std::max(v - previous, 1e-6f);
                    hit_shading(t_hit, s.mode == RenderMode::normals);
                    break;
                }
                previous = v;
            }
            if (s.mode == RenderMode::mip) rgba[1] = rgba[2] = rgba[0], rgba[3] = 1;
            std::uint8_t* o = image.rgba.data() + 4 * (x + s.width * y);
            for (std::size_t c = 0; c < 4; ++c) o[c] = to_byte(rgba[c]);
        }
    });
    return image;
}

}  // namespace tamr
