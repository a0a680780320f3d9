#include "tamr/view/viewer_state.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

const char* const kKeys[] = {"shading", "rank", "feature-scale", "level", "tf", "opacity", "mode", "iso", "camera", "orbit", "pan", "zoom",
                             "clip", "clip-plane", "bookmark", "restore", "reset", "slice", "slice-at", "frames", "screenshot",
                             "capture", "quit"};

std::string trim(const std::string& s) {
    const auto a = s.find_first_not_of(" \t\n"), b = s.find_last_not_of(" \t\n");
    return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

double to_number(const ViewerAction& a) {
    char* end = nullptr;
    const double v = std::strtod(a.value.c_str(), &end);
    if (a.value.empty() || *end != '\0' || !std::isfinite(v)) throw InvalidArgument(a.key + "=" + a.value + ": a number is expected");
    return v;
}

std::array<double, 2> to_pair(const ViewerAction& a) {
    double x = 0, y = 0;
    char tail = 0;
    if (std::sscanf(a.value.c_str(), "%lf,%lf%c", &x, &y, &tail) != 2) throw InvalidArgument(a.key + "=" + a.value + ": expected DX,DY");
    return {x, y};
}

}  // namespace

void orbit(Camera& c, double dx, double dy, double degrees_per_pixel) {
    c.azimuth_deg = std::fmod(c.azimuth_deg - dx * degrees_per_pixel, 360.0);
    c.elevation_deg = std::clamp(c.elevation_deg + dy * degrees_per_pixel, -89.0, 89.0);
}

void pan(Camera& c, double dx, double dy, double viewport_height) {
    if (!(viewport_height > 0)) return;
    // In the plane of the camera's right and up vectors at the target: a viewport height spans
    // 2 tan(fov / 2) distance.
    const CameraBasis b = camera_basis(c);
    const auto& right = b.right;
    const auto& up = b.up;
    const double scale = 2 * c.distance * std::tan(0.5 * c.fov_deg * M_PI / 180) / viewport_height;
    for (std::size_t n = 0; n < 3; ++n) c.target[n] += scale * (-dx * right[n] + dy * up[n]);
}

void zoom(Camera& c, double steps) { c.distance = std::clamp(c.distance * std::pow(0.9, steps), 0.05, 50.0); }

std::vector<ViewerAction> parse_viewer_actions(const std::string& script) {
    std::vector<ViewerAction> out;
    std::size_t start = 0;
    while (start <= script.size()) {
        const std::size_t end = std::min(script.find(';', start), script.size());
        const std::string part = trim(script.substr(start, end - start));
        start = end + 1;
        if (part.empty()) continue;
        const auto eq = part.find('=');
        ViewerAction a{trim(part.substr(0, eq)), eq == std::string::npos ? "" : trim(part.substr(eq + 1))};
        if (std::find(std::begin(kKeys), std::end(kKeys), a.key) == std::end(kKeys)) {
            std::string known;
            for (const char* k : kKeys) known += (known.empty() ? "" : ", ") + std::string(k);
            throw InvalidArgument("unknown viewer action '" + a.key + "' (known: " + known + ")");
        }
        out.push_back(std::move(a));
    }
    return out;
}

bool apply_viewer_action(ViewerState& s, const ViewerAction& a) {
    const std::string& k = a.key;
    if (k == "frames" || k == "screenshot" || k == "capture" || k == "quit") return false;
    if (k == "shading") {
        if (a.value != "on" && a.value != "off") throw InvalidArgument("shading=" + a.value + ": on or off");
        s.settings.shading = a.value == "on";
    } else if (k == "rank") {
        const double r = to_number(a);
        if (!(r >= 0 && r <= 65535 && r == std::floor(r))) throw InvalidArgument("rank=" + a.value + ": a whole number >= 0 (0: stored)");
        s.lod.rank = std::size_t(r);
        if (s.lod.by == LodOptions::By::feature_scale) s.lod.by = LodOptions::By::rank;
    } else if (k == "feature-scale") {
        const double e = to_number(a);
        if (!(e >= 0)) throw InvalidArgument("feature-scale=" + a.value + ": must be >= 0");
        s.lod.by = LodOptions::By::feature_scale;
        s.lod.feature_scale = e;
    } else if (k == "level") {
        const double l = to_number(a);
        if (l < 0) {  // level=-1: back to levels by screen size
            s.lod.by = LodOptions::By::rank;
        } else {
            s.lod.by = LodOptions::By::level;
            s.lod.level = std::size_t(l);
        }
    } else if (k == "tf") {
        if (a.value.size() > 5 && a.value.substr(a.value.size() - 5) == ".json") {
            s.tf = read_transfer_function(a.value);
        } else {
            (void)TransferFunction::preset(a.value);  // throws for an unknown name
            const float scale = s.tf.opacity_scale;
            s.tf = TransferFunctionFile{};
            s.tf.preset = a.value;
            s.tf.opacity_scale = scale;
        }
        s.update_tf();
    } else if (k == "opacity") {
        const double v = to_number(a);
        if (!(v >= 0)) throw InvalidArgument("opacity=" + a.value + ": must be >= 0");
        s.tf.opacity_scale = float(v);
        s.update_tf();
    } else if (k == "mode") {
        s.show_bricks = a.value == "bricks";
        s.settings.mode = s.show_bricks ? RenderMode::dvr : parse_render_mode(a.value);
    } else if (k == "iso") {
        const double v = to_number(a);
        if (!(v >= 0 && v <= 1)) throw InvalidArgument("iso=" + a.value + ": must lie in [0, 1]");
        s.settings.iso = float(v);
    } else if (k == "camera") {
        const Camera c = Camera::parse(a.value);
        s.settings.camera.azimuth_deg = c.azimuth_deg, s.settings.camera.elevation_deg = c.elevation_deg;
        s.settings.camera.distance = c.distance;
    } else if (k == "orbit") {
        const auto d = to_pair(a);
        orbit(s.settings.camera, d[0], d[1]);
    } else if (k == "pan") {
        const auto d = to_pair(a);
        pan(s.settings.camera, d[0], d[1], double(s.settings.height));
    } else if (k == "zoom") {
        zoom(s.settings.camera, to_number(a));
    } else if (k == "clip") {
        s.settings.clip_box = RenderSettings::parse_clip_box(a.value);
    } else if (k == "clip-plane") {
        s.settings.clip_plane = a.value == "off" ? std::array<float, 4>{0, 0, 0, 0} : RenderSettings::parse_clip_plane(a.value);
    } else if (k == "bookmark") {
        if (a.value.empty()) throw InvalidArgument("bookmark=NAME: a name is needed");
        const auto same = std::find_if(s.bookmarks.begin(), s.bookmarks.end(), [&](const NamedCamera& b) { return b.name == a.value; });
        if (same != s.bookmarks.end()) same->camera = s.settings.camera;
        else s.bookmarks.push_back({a.value, s.settings.camera});
    } else if (k == "restore") {
        const auto it = std::find_if(s.bookmarks.begin(), s.bookmarks.end(), [&](const NamedCamera& b) { return b.name == a.value; });
        if (it == s.bookmarks.end()) throw InvalidArgument("restore=" + a.value + ": no such bookmark");
        s.settings.camera = it->camera;
    } else if (k == "reset") {
        s.settings.camera = s.home;
    } else if (k == "slice") {
        if (a.value == "off") {
            s.show_slice = false;
        } else {
            if (a.value != "x" && a.value != "y" && a.value != "z") throw InvalidArgument("slice=" + a.value + ": x, y, z or off");
            s.show_slice = true;
            s.slice_axis = a.value[0] - 'x';
        }
    } else if (k == "slice-at") {
        const double v = to_number(a);
        if (!(v >= 0 && v <= 1)) throw InvalidArgument("slice-at=" + a.value + ": must lie in [0, 1]");
        s.slice_at = float(v);
    }
    return true;
}

}  // namespace tamr
