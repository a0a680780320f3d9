#include "tamr/render/render_types.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {
// Far enough for any view of the box (longest edge 1); near enough that float ray parameters
// still advance by a sample step.
constexpr double kMaxCameraDistance = 1e4;
}  // namespace

std::string render_mode_name(RenderMode m) {
    switch (m) {
        case RenderMode::dvr: return "dvr";
        case RenderMode::mip: return "mip";
        case RenderMode::iso: return "iso";
        case RenderMode::normals: return "normals";
    }
    return "?";
}

RenderMode parse_render_mode(const std::string& name) {
    for (const RenderMode m : {RenderMode::dvr, RenderMode::mip, RenderMode::iso, RenderMode::normals})
        if (render_mode_name(m) == name) return m;
    throw InvalidArgument("unknown render mode '" + name + "' (dvr, mip, iso or normals)");
}

Camera Camera::parse(const std::string& text) {
    Camera c;
    double v[3];
    char tail = 0;
    if (std::sscanf(text.c_str(), "%lf,%lf,%lf%c", &v[0], &v[1], &v[2], &tail) != 3 || !std::isfinite(v[0]) ||
        !(std::abs(v[0]) <= 1e6) || !(std::abs(v[1]) <= 89.9) || !(v[2] > 0) || !(v[2] <= kMaxCameraDistance))
        throw InvalidArgument("camera '" + text + "': expected finite az,el,dist with |az| <= 1e6 degrees, |el| < 90 "
                              "degrees and dist in (0, 1e4]");
    c.azimuth_deg = v[0];
    c.elevation_deg = v[1];
    c.distance = v[2];
    return c;
}

TransferFunction TransferFunction::preset(const std::string& name) {
    TransferFunction tf;
    tf.table.resize(256);
    for (std::size_t i = 0; i < 256; ++i) {
        const float v = float(i) / 255.f;
        std::array<float, 4>& e = tf.table[i];
        if (name == "grey") {
            e = {v, v, v, v * v * 0.5f};
        } else if (name == "bone") {
            // Soft tissue (about 0.3-0.5 of a CT range) faint and reddish, bone (above 0.6) opaque and bright.
            const float soft = std::clamp((v - 0.3f) / 0.2f, 0.f, 1.f) * (1 - std::clamp((v - 0.55f) / 0.1f, 0.f, 1.f));
            const float bone = std::clamp((v - 0.6f) / 0.15f, 0.f, 1.f);
            e = {0.9f * soft + bone, 0.5f * soft + 0.95f * bone, 0.4f * soft + 0.85f * bone, 0.03f * soft + 0.6f * bone};
        } else if (name == "hot") {
            e = {std::clamp(3 * v, 0.f, 1.f), std::clamp(3 * v - 1, 0.f, 1.f), std::clamp(3 * v - 2, 0.f, 1.f), v * 0.4f};
        } else {
            throw InvalidArgument("unknown transfer function preset '" + name + "' (grey, bone or hot)");
        }
    }
    return tf;
}

std::array<float, 4> TransferFunction::at(float v) const {
    const float x = std::clamp(v, 0.f, 1.f) * float(table.size() - 1);
    const std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(x), table.size() - 2);
    const float t = x - float(i);
    std::array<float, 4> out;
    for (std::size_t c = 0; c < 4; ++c) out[c] = table[i][c] + t * (table[i + 1][c] - table[i][c]);
    return out;
}

PreintegratedTable PreintegratedTable::build(const TransferFunction& tf, float step) {
    const std::size_t n = kSize, m = tf.table.size();
    if (m < 2) throw InvalidArgument("preintegration: a transfer function of at least 2 entries");
    // Prefix integrals over the entries (trapezoids in table-index units) of the extinction and
    // of colour times extinction; the table's value v sits at index v (n - 1).
    std::vector<double> tau(m), big_t(m, 0.0);
    std::vector<std::array<double, 3>> big_c(m, {0, 0, 0});
    for (std::size_t i = 0; i < m; ++i) tau[i] = -std::log(1.0 - std::min(double(tf.table[i][3]), 0.9999));
    for (std::size_t i = 1; i < m; ++i) {
        big_t[i] = big_t[i - 1] + 0.5 * (tau[i - 1] + tau[i]);
        for (std::size_t c = 0; c < 3; ++c)
            big_c[i][c] = big_c[i - 1][c] + 0.5 * (tau[i - 1] * tf.table[i - 1][c] + tau[i] * tf.table[i][c]);
    }
    // The integrals at any index x, linear inside an interval (the trapezoid of a linear
    // function, close enough at 256 entries).
    const auto integral = [&](double x, std::array<double, 4>& out) {
        x = std::clamp(x, 0.0, double(m - 1));
        const std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(x), m - 2);
        const double w = x - double(i);
        out[3] = big_t[i] + w * (big_t[i + 1] - big_t[i]);
        for (std::size_t c = 0; c < 3; ++c) out[c] = big_c[i][c] + w * (big_c[i + 1][c] - big_c[i][c]);
    };
    PreintegratedTable p;
    p.rgba.resize(n * n);
    for (std::size_t b = 0; b < n; ++b)
        for (std::size_t f = 0; f < n; ++f) {
            const double xf = double(f) / double(n - 1) * double(m - 1), xb = double(b) / double(n - 1) * double(m - 1);
            std::array<float, 4>& e = p.rgba[f + n * b];
            double mean_tau = 0;
            std::array<double, 3> colour{};
            if (f == b) {
                const auto c = tf.at(float(f) / float(n - 1));
                mean_tau = -std::log(1.0 - std::min(double(c[3]), 0.9999));
                for (std::size_t ch = 0; ch < 3; ++ch) colour[ch] = c[ch];
            } else {
                std::array<double, 4> a, z;
                integral(xf, a), integral(xb, z);
                const double span = xb - xf, dt = z[3] - a[3];
                mean_tau = dt / span;
                for (std::size_t ch = 0; ch < 3; ++ch) {
                    if (std::abs(dt) > 1e-12) colour[ch] = (z[ch] - a[ch]) / dt;
                    else colour[ch] = 0.5 * (tf.at(float(f) / float(n - 1))[ch] + tf.at(float(b) / float(n - 1))[ch]);
                }
            }
            e[3] = float(1.0 - std::exp(-double(step) * std::max(mean_tau, 0.0)));
            for (std::size_t ch = 0; ch < 3; ++ch) e[ch] = float(std::clamp(colour[ch], 0.0, 1.0));
        }
    return p;
}

std::array<float, 4> PreintegratedTable::at(float front, float back) const {
    // GL_LINEAR at texel centres, clamped to the edge.
    const auto coordinate = [](float v, std::size_t& i, float& w) {
        const float x = std::clamp(v, 0.f, 1.f) * float(kSize - 1);
        i = std::min<std::size_t>(static_cast<std::size_t>(x), kSize - 2);
        w = x - float(i);
    };
    std::size_t i, j;
    float u, w;
    coordinate(front, i, u), coordinate(back, j, w);
    std::array<float, 4> out;
    for (std::size_t c = 0; c < 4; ++c) {
        const float a = rgba[i + kSize * j][c] + u * (rgba[i + 1 + kSize * j][c] - rgba[i + kSize * j][c]);
        const float b = rgba[i + kSize * (j + 1)][c] + u * (rgba[i + 1 + kSize * (j + 1)][c] - rgba[i + kSize * (j + 1)][c]);
        out[c] = a + w * (b - a);
    }
    return out;
}

Image slice_image(const float* volume, const std::array<std::size_t, 3>& dims, std::size_t axis, std::size_t index,
                  const TransferFunction& tf) {
    if (axis > 2 || index >= dims[axis]) throw InvalidArgument("slice: plane outside the volume");
    const std::size_t a = axis == 0 ? 1 : 0, b = axis == 2 ? 1 : 2;  // the image's horizontal and vertical axes
    Image image{dims[a], dims[b], std::vector<std::uint8_t>(4 * dims[a] * dims[b])};
    for (std::size_t r = 0; r < image.height; ++r)
        for (std::size_t c = 0; c < image.width; ++c) {
            std::array<std::size_t, 3> p{};
            p[axis] = index, p[a] = c, p[b] = image.height - 1 - r;
            const auto e = tf.at(volume[p[0] + dims[0] * (p[1] + dims[1] * p[2])]);
            std::uint8_t* px = image.rgba.data() + 4 * (c + image.width * r);
            for (std::size_t ch = 0; ch < 3; ++ch) px[ch] = static_cast<std::uint8_t>(std::clamp(e[ch], 0.f, 1.f) * 255.f + 0.5f);
            px[3] = 255;
        }
    return image;
}

CameraBasis camera_basis(const Camera& c) {
    const double az = c.azimuth_deg * M_PI / 180, el = c.elevation_deg * M_PI / 180;
    CameraBasis b;
    // From the orbit position (cos el sin az, sin el, cos el cos az) toward the target.
    b.forward = {-std::cos(el) * std::sin(az), -std::sin(el), -std::cos(el) * std::cos(az)};
    b.right = {-b.forward[2], 0, b.forward[0]};
    const double rl = std::sqrt(b.right[0] * b.right[0] + b.right[2] * b.right[2]);
    for (double& v : b.right) v /= rl;
    const auto& f = b.forward;
    const auto& r = b.right;
    b.up = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]};
    return b;
}

RayFrame ray_frame(const RenderSettings& s, const std::array<std::size_t, 3>& dims, const std::array<double, 3>& spacing) {
    if (s.width < 1 || s.height < 1) throw InvalidArgument("render: an image of at least 1 x 1");
    if (!(s.samples_per_voxel > 0) || !(s.samples_per_voxel <= 1024))
        throw InvalidArgument("render: samples per voxel must be in (0, 1024]");
    // Settings can come from files and the library's callers, not only from parse(): a
    // non-finite or far-away camera gives rays whose sample positions never advance.
    const Camera& c = s.camera;
    const bool finite_target = std::all_of(c.target.begin(), c.target.end(), [](double x) { return std::abs(x) <= 1e3; });
    if (!(std::abs(c.azimuth_deg) <= 1e6) || !(std::abs(c.elevation_deg) <= 90) || !(c.distance > 0) ||
        !(c.distance <= kMaxCameraDistance) || !(c.fov_deg > 0 && c.fov_deg < 180) || !finite_target)
        throw InvalidArgument("render: camera needs finite angles, a distance in (0, 1e4], a field of view in (0, 180) "
                              "degrees and a target within 1e3 box units");
    if (!std::isfinite(s.iso) || !std::isfinite(s.termination) ||
        !std::all_of(s.clip_box.begin(), s.clip_box.end(), [](float x) { return std::isfinite(x); }) ||
        !std::all_of(s.clip_plane.begin(), s.clip_plane.end(), [](float x) { return std::isfinite(x); }))
        throw InvalidArgument("render: iso, termination, clip box and clip plane must be finite");
    RayFrame f;
    std::array<double, 3> extent;
    double longest = 0, shortest_voxel = 1e300;
    for (std::size_t n = 0; n < 3; ++n) {
        extent[n] = double(dims[n]) * spacing[n];
        longest = std::max(longest, extent[n]);
    }
    for (std::size_t n = 0; n < 3; ++n) {
        f.half_extent[n] = float(0.5 * extent[n] / longest);
        shortest_voxel = std::min(shortest_voxel, spacing[n] / longest);
    }
    f.dt = float(shortest_voxel / s.samples_per_voxel);
    f.step_scale = float(1.0 / s.samples_per_voxel);
    const CameraBasis basis = camera_basis(s.camera);
    const auto& fw = basis.forward;
    const auto& rt = basis.right;
    const auto& up = basis.up;
    std::array<double, 3> eye;
    for (std::size_t n = 0; n < 3; ++n) eye[n] = s.camera.target[n] - s.camera.distance * fw[n];
    for (std::size_t n = 0; n < 3; ++n) {
        f.eye[n] = float(eye[n]);
        f.forward[n] = float(fw[n]);
        f.right[n] = float(rt[n]);
        f.up[n] = float(up[n]);
    }
    for (std::size_t n = 0; n < 3; ++n) {
        f.clip_lo[n] = -f.half_extent[n] + 2 * f.half_extent[n] * s.clip_box[n];
        f.clip_hi[n] = -f.half_extent[n] + 2 * f.half_extent[n] * s.clip_box[n + 3];
    }
    f.tan_half = float(std::tan(0.5 * s.camera.fov_deg * M_PI / 180));
    f.aspect = float(double(s.width) / double(s.height));
    return f;
}

std::array<float, 2> ray_interval(const RayFrame& f, const RenderSettings& s, const std::array<float, 3>& d) {
    float t0 = 0, t1 = 1e30f;
    for (std::size_t n = 0; n < 3; ++n) {
        const float inv = 1.f / d[n];
        float a = (f.clip_lo[n] - f.eye[n]) * inv, b = (f.clip_hi[n] - f.eye[n]) * inv;
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a), t1 = std::min(t1, b);
    }
    // n . u(t) <= d with u(t) = (eye + t dir + half) / (2 half): a + b t <= d.
    const auto& p = s.clip_plane;
    if (p[0] != 0 || p[1] != 0 || p[2] != 0) {
        float a = 0, b = 0;
        for (std::size_t n = 0; n < 3; ++n) {
            a += p[n] * (f.eye[n] + f.half_extent[n]) / (2 * f.half_extent[n]);
            b += p[n] * d[n] / (2 * f.half_extent[n]);
        }
        if (b > 0) t1 = std::min(t1, (p[3] - a) / b);
        else if (b < 0) t0 = std::max(t0, (p[3] - a) / b);
        else if (a > p[3]) t1 = t0;
    }
    return {t0, t1};
}

std::array<float, 6> RenderSettings::parse_clip_box(const std::string& text) {
    std::array<float, 6> b;
    char tail = 0;
    const bool read = std::sscanf(text.c_str(), "%f,%f,%f,%f,%f,%f%c", &b[0], &b[1], &b[2], &b[3], &b[4], &b[5], &tail) == 6;
    bool ok = read;
    // Written so that NaN fails every comparison.
    for (std::size_t n = 0; n < 3 && ok; ++n) ok = b[n] >= 0 && b[n + 3] <= 1 && b[n] < b[n + 3];
    if (!ok) throw InvalidArgument("clip box '" + text + "': expected x0,y0,z0,x1,y1,z1 in [0, 1] with x0 < x1, y0 < y1, z0 < z1");
    return b;
}

std::array<float, 4> RenderSettings::parse_clip_plane(const std::string& text) {
    std::array<float, 4> p;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%f,%f,%f,%f%c", &p[0], &p[1], &p[2], &p[3], &tail) != 4 ||
        !std::all_of(p.begin(), p.end(), [](float x) { return std::isfinite(x); }) || (p[0] == 0 && p[1] == 0 && p[2] == 0))
        throw InvalidArgument("clip plane '" + text + "': expected finite nx,ny,nz,d with a non-zero normal");
    return p;
}

}  // namespace tamr
