#pragma once
// The JSON files `tamr render` reads and `tamr view` writes (docs/format.md, "Render files"):
// cameras (bookmarks), transfer functions (control points) and camera paths (keyframes).
#include <filesystem>
#include <string>
#include <vector>

#include "tamr/render/render_types.hpp"

namespace tamr {

struct NamedCamera {
    std::string name;
    Camera camera;
};

/// {"cameras": [{"name": "top", "azimuth_deg": 30, "elevation_deg": 20, "distance": 2.2,
/// "fov_deg": 30, "target": [0, 0, 0]}, ...]}; a missing field keeps Camera's default. Throws
/// IoError when the file cannot be read, FormatError naming the field that is wrong.
std::vector<NamedCamera> read_cameras(const std::filesystem::path& path);
void write_cameras(const std::filesystem::path& path, const std::vector<NamedCamera>& cameras);
/// The camera called `name` in the file (empty: the first). Throws InvalidArgument listing the
/// names when there is none of that name.
Camera read_camera(const std::filesystem::path& path, const std::string& name = "");

/// A transfer function's control points: value in [0, 1] (increasing) and straight RGBA.
struct TfPoint {
    float value = 0;
    std::array<float, 4> rgba{0, 0, 0, 0};
};
/// The 256-entry table through the points (linear between them, constant beyond the ends),
/// alpha scaled by `opacity_scale` (clamped to 1). Throws InvalidArgument for no points,
/// values outside [0, 1] or out of order, colours outside [0, 1].
TransferFunction transfer_function_from_points(const std::vector<TfPoint>& points, float opacity_scale = 1);

/// {"points": [[value, r, g, b, a], ...], "opacity_scale": 1} or {"preset": "bone", "opacity_scale": 1}.
struct TransferFunctionFile {
    std::string preset;            ///< empty when given by points
    std::vector<TfPoint> points;
    float opacity_scale = 1;
    TransferFunction table() const;
};
TransferFunctionFile read_transfer_function(const std::filesystem::path& path);
void write_transfer_function(const std::filesystem::path& path, const TransferFunctionFile& tf);
/// A preset name or a path to a .json file.
TransferFunction transfer_function(const std::string& preset_or_path);

/// {"keyframes": [{"time": 0, <camera fields>}, {"time": 1, ...}]}, times increasing; the camera
/// between two keyframes interpolates every field linearly (an orbit: azimuth 0 to 360; a zoom
/// to a point: distance and target).
struct CameraPath {
    std::vector<double> times;
    std::vector<Camera> cameras;
    /// The camera at time t, clamped to the first and last keyframes.
    Camera at(double t) const;
    /// Frame f of n along the whole path (f = 0 the first keyframe, f = n - 1 the last).
    Camera frame(std::size_t f, std::size_t n) const;
};
CameraPath read_camera_path(const std::filesystem::path& path);
void write_camera_path(const std::filesystem::path& path, const CameraPath& camera_path);

}  // namespace tamr
