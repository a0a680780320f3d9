#include "tamr/render/render_files.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

using nlohmann::json;

json read_json(const std::filesystem::path& path) {
    std::ifstream in(path);
    if (!in) throw IoError("cannot read " + path.string());
    try {
        return json::parse(in);
    } catch (const json::exception& e) {
        throw FormatError(path.string() + " is not valid JSON: " + e.what());
    }
}

void write_json(const std::filesystem::path& path, const json& j) {
    const std::filesystem::path temporary = path.string() + ".partial";
    {
        std::ofstream out(temporary, std::ios::trunc);
        out << j.dump(2) << "\n";
        if (!out) throw IoError("cannot write " + temporary.string());
    }
    std::filesystem::rename(temporary, path);
}

double number(const json& j, const char* field, double fallback, const std::string& where) {
    if (!j.contains(field)) return fallback;
    if (!j[field].is_number()) throw FormatError(where + ": '" + field + "' must be a number");
    const double v = j[field].get<double>();
    if (!std::isfinite(v)) throw FormatError(where + ": '" + field + "' must be finite");
    return v;
}

Camera camera_from(const json& j, const std::string& where) {
    if (!j.is_object()) throw FormatError(where + ": a camera is an object");
    Camera c;
    c.azimuth_deg = number(j, "azimuth_deg", c.azimuth_deg, where);
    c.elevation_deg = number(j, "elevation_deg", c.elevation_deg, where);
    c.distance = number(j, "distance", c.distance, where);
    c.fov_deg = number(j, "fov_deg", c.fov_deg, where);
    if (j.contains("target")) {
        const json& t = j["target"];
        if (!t.is_array() || t.size() != 3 || !t[0].is_number() || !t[1].is_number() || !t[2].is_number())
            throw FormatError(where + ": 'target' must be [x, y, z]");
        for (std::size_t n = 0; n < 3; ++n) c.target[n] = t[n].get<double>();
    }
    if (!(c.distance > 0)) throw FormatError(where + ": 'distance' must be > 0");
    if (std::abs(c.elevation_deg) > 89.9) throw FormatError(where + ": 'elevation_deg' must be within (-90, 90)");
    if (!(c.fov_deg > 0 && c.fov_deg < 180)) throw FormatError(where + ": 'fov_deg' must be within (0, 180)");
    return c;
}

json camera_json(const Camera& c) {
    return json{{"azimuth_deg", c.azimuth_deg}, {"elevation_deg", c.elevation_deg}, {"distance", c.distance},
                {"fov_deg", c.fov_deg}, {"target", {c.target[0], c.target[1], c.target[2]}}};
}

}  // namespace

std::vector<NamedCamera> read_cameras(const std::filesystem::path& path) {
    const json j = read_json(path);
    const std::string where = path.string();
    if (!j.is_object() || !j.contains("cameras") || !j["cameras"].is_array() || j["cameras"].empty())
        throw FormatError(where + ": expected {\"cameras\": [{...}, ...]} with at least one camera");
    std::vector<NamedCamera> out;
    for (std::size_t i = 0; i < j["cameras"].size(); ++i) {
        const json& c = j["cameras"][i];
        const std::string at = where + " camera " + std::to_string(i);
        NamedCamera n;
        n.camera = camera_from(c, at);
        if (c.contains("name")) {
            if (!c["name"].is_string()) throw FormatError(at + ": 'name' must be a string");
            n.name = c["name"].get<std::string>();
        }
        out.push_back(std::move(n));
    }
    return out;
}

void write_cameras(const std::filesystem::path& path, const std::vector<NamedCamera>& cameras) {
    json list = json::array();
    for (const NamedCamera& c : cameras) {
        json e = camera_json(c.camera);
        e["name"] = c.name;
        list.push_back(e);
    }
    write_json(path, json{{"cameras", list}});
}

Camera read_camera(const std::filesystem::path& path, const std::string& name) {
    const auto cameras = read_cameras(path);
    if (name.empty()) return cameras.front().camera;
    std::string names;
    for (const NamedCamera& c : cameras) {
        if (c.name == name) return c.camera;
        names += (names.empty() ? "" : ", ") + c.name;
    }
    throw InvalidArgument(path.string() + " has no camera '" + name + "' (it has: " + names + ")");
}

TransferFunction transfer_function_from_points(const std::vector<TfPoint>& points, float opacity_scale) {
    if (points.empty()) throw InvalidArgument("transfer function: no control points");
    if (!(opacity_scale >= 0) || !std::isfinite(opacity_scale)) throw InvalidArgument("transfer function: opacity scale must be >= 0");
    for (std::size_t i = 0; i < points.size(); ++i) {
        const TfPoint& p = points[i];
        if (!(p.value >= 0 && p.value <= 1)) throw InvalidArgument("transfer function: point values must lie in [0, 1]");
        if (i > 0 && p.value < points[i - 1].value) throw InvalidArgument("transfer function: point values must not decrease");
        for (const float c : p.rgba)
            if (!(c >= 0 && c <= 1)) throw InvalidArgument("transfer function: colours and opacities must lie in [0, 1]");
    }
    TransferFunction tf;
    tf.table.resize(256);
    for (std::size_t i = 0; i < 256; ++i) {
        const float v = float(i) / 255.f;
        std::array<float, 4> e = points.front().rgba;
        if (v >= points.back().value) {
            e = points.back().rgba;
        } else if (v > points.front().value) {
            const auto hi = std::upper_bound(points.begin(), points.end(), v, [](float x, const TfPoint& p) { return x < p.value; });
            const TfPoint& b = *hi;
            const TfPoint& a = *(hi - 1);
            const float t = b.value > a.value ? (v - a.value) / (b.value - a.value) : 1.f;
            for (std::size_t c = 0; c < 4; ++c) e[c] = a.rgba[c] + t * (b.rgba[c] - a.rgba[c]);
        }
        e[3] = std::min(1.f, e[3] * opacity_scale);
        tf.table[i] = e;
    }
    return tf;
}

TransferFunction TransferFunctionFile::table() const {
    if (!preset.empty()) {
        TransferFunction tf = TransferFunction::preset(preset);
        for (auto& e : tf.table) e[3] = std::min(1.f, e[3] * opacity_scale);
        return tf;
    }
    return transfer_function_from_points(points, opacity_scale);
}

TransferFunctionFile read_transfer_function(const std::filesystem::path& path) {
    const json j = read_json(path);
    const std::string where = path.string();
    if (!j.is_object()) throw FormatError(where + ": expected {\"points\": [[value, r, g, b, a], ...]} or {\"preset\": name}");
    TransferFunctionFile f;
    f.opacity_scale = float(number(j, "opacity_scale", 1.0, where));
    if (j.contains("preset")) {
        if (!j["preset"].is_string()) throw FormatError(where + ": 'preset' must be a string");
        f.preset = j["preset"].get<std::string>();
    } else if (j.contains("points") && j["points"].is_array()) {
        for (const json& p : j["points"]) {
            if (!p.is_array() || p.size() != 5 || !std::all_of(p.begin(), p.end(), [](const json& x) { return x.is_number(); }))
                throw FormatError(where + ": each point is [value, r, g, b, a]");
            f.points.push_back({p[0].get<float>(), {p[1].get<float>(), p[2].get<float>(), p[3].get<float>(), p[4].get<float>()}});
        }
    } else {
        throw FormatError(where + ": expected 'points' or 'preset'");
    }
    try {
        (void)f.table();
    } catch (const InvalidArgument& e) {
        throw FormatError(where + ": " + e.what());
    }
    return f;
}

void write_transfer_function(const std::filesystem::path& path, const TransferFunctionFile& tf) {
    json j{{"opacity_scale", tf.opacity_scale}};
    if (!tf.preset.empty()) {
        j["preset"] = tf.preset;
    } else {
        json points = json::array();
        for (const TfPoint& p : tf.points) points.push_back({p.value, p.rgba[0], p.rgba[1], p.rgba[2], p.rgba[3]});
        j["points"] = points;
    }
    write_json(path, j);
}

TransferFunction transfer_function(const std::string& preset_or_path) {
    if (preset_or_path.size() > 5 && preset_or_path.substr(preset_or_path.size() - 5) == ".json")
        return read_transfer_function(preset_or_path).table();
    return TransferFunction::preset(preset_or_path);
}

Camera CameraPath::at(double t) const {
    if (cameras.empty()) throw InvalidArgument("camera path: no keyframes");
    if (t <= times.front()) return cameras.front();
    if (t >= times.back()) return cameras.back();
    const std::size_t i = std::size_t(std::upper_bound(times.begin(), times.end(), t) - times.begin()) - 1;
    const double w = (t - times[i]) / (times[i + 1] - times[i]);
    const Camera& a = cameras[i];
    const Camera& b = cameras[i + 1];
    const auto lerp = [&](double x, double y) { return x + w * (y - x); };
    Camera c;
    c.azimuth_deg = lerp(a.azimuth_deg, b.azimuth_deg);
    c.elevation_deg = lerp(a.elevation_deg, b.elevation_deg);
    c.distance = lerp(a.distance, b.distance);
    c.fov_deg = lerp(a.fov_deg, b.fov_deg);
    for (std::size_t n = 0; n < 3; ++n) c.target[n] = lerp(a.target[n], b.target[n]);
    return c;
}

Camera CameraPath::frame(std::size_t f, std::size_t n) const {
    if (cameras.empty()) throw InvalidArgument("camera path: no keyframes");
    const double u = n > 1 ? double(f) / double(n - 1) : 0.0;
    return at(times.front() + u * (times.back() - times.front()));
}

CameraPath read_camera_path(const std::filesystem::path& path) {
    const json j = read_json(path);
    const std::string where = path.string();
    if (!j.is_object() || !j.contains("keyframes") || !j["keyframes"].is_array() || j["keyframes"].empty())
        throw FormatError(where + ": expected {\"keyframes\": [{\"time\": 0, ...camera...}, ...]}");
    CameraPath p;
    for (std::size_t i = 0; i < j["keyframes"].size(); ++i) {
        const json& k = j["keyframes"][i];
        const std::string at = where + " keyframe " + std::to_string(i);
        p.cameras.push_back(camera_from(k, at));
        const double t = number(k, "time", double(i), at);
        if (!p.times.empty() && !(t > p.times.back())) throw FormatError(at + ": times must increase");
        p.times.push_back(t);
    }
    return p;
}

void write_camera_path(const std::filesystem::path& path, const CameraPath& camera_path) {
    json list = json::array();
    for (std::size_t i = 0; i < camera_path.cameras.size(); ++i) {
        json k = camera_json(camera_path.cameras[i]);
        k["time"] = camera_path.times.at(i);
        list.push_back(k);
    }
    write_json(path, json{{"keyframes", list}});
}

}  // namespace tamr
