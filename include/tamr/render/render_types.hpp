#pragma once
// What every renderer shares (Sec. 3.1, 7.5): the camera, the transfer function, the render
// settings and the image. The CPU reference ray caster (cpu_raycaster.hpp) and the GL one
// (gl_raycaster.hpp) follow the same definitions sample for sample:
//  - the volume fills a box centred at the origin whose longest physical edge (dims x spacing)
//    is 1; a sample at box point p reads texture coordinate (p + e/2) / e with texel centres at
//    (i + 1/2) / n, trilinear, clamped to the edge (OpenGL's GL_LINEAR + CLAMP_TO_EDGE);
//  - rays from an orbit camera; samples at t0 + (k + 1/2) dt inside the box, dt = voxel / rate;
//  - values normalized to [0, 1] over the volume's range before anything else.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "tamr/image/image.hpp"

namespace tamr {

enum class RenderMode { dvr, mip, iso, normals };
std::string render_mode_name(RenderMode m);
RenderMode parse_render_mode(const std::string& name);  ///< InvalidArgument listing the modes

struct Camera {
    double azimuth_deg = 30, elevation_deg = 20;  ///< orbit angles around the box centre
    double distance = 2.2;                        ///< from the centre, in box units (longest edge 1)
    double fov_deg = 30;                          ///< vertical field of view
    std::array<double, 3> target{0, 0, 0};        ///< the point orbited and looked at (box units; 0 = centre)
    /// Parses "az,el,dist" (degrees, degrees, box units). Throws InvalidArgument.
    static Camera parse(const std::string& text);
};

/// The camera's unit vectors: forward (toward the target), right = forward x world up (0, 1, 0),
/// up = right x forward. Rays are shot in this basis (ray_frame) and drags pan in it.
struct CameraBasis {
    std::array<double, 3> forward, right, up;
};
CameraBasis camera_basis(const Camera& camera);

/// A 1D transfer function: 256 RGBA entries (straight alpha, each in [0, 1]) over the normalized
/// value [0, 1], linearly interpolated; alpha is the opacity of one voxel-length step.
struct TransferFunction {
    std::vector<std::array<float, 4>> table;
    /// "grey" (ramp), "bone" (soft tissue faint, bone opaque), "hot" (black-red-yellow-white).
    static TransferFunction preset(const std::string& name);
    std::array<float, 4> at(float v) const;
};

/// The preintegrated transfer function (Engel et al. 2001; Sec. 3.1's emission-absorption over
/// a ray segment instead of at its end point): for a segment whose values run linearly from
/// `front` to `back` over `step` voxel lengths, the opacity 1 - exp(-step * mean extinction),
/// extinction tau = -ln(1 - alpha) per voxel length, and the extinction-weighted mean colour
/// (self-attenuation inside the segment neglected). At front == back it is the post-classified
/// entry with the step's opacity correction, so thin features between two samples are no
/// longer missed. 256 x 256 entries, front fastest, looked up bilinearly at texel centres (as
/// a GL_LINEAR 2D texture).
struct PreintegratedTable {
    static constexpr std::size_t kSize = 256;
    std::vector<std::array<float, 4>> rgba;  ///< kSize x kSize
    static PreintegratedTable build(const TransferFunction& tf, float step);
    std::array<float, 4> at(float front, float back) const;
};

struct RenderSettings {
    std::size_t width = 512, height = 512;
    Camera camera;
    TransferFunction tf = TransferFunction::preset("grey");
    RenderMode mode = RenderMode::dvr;
    double samples_per_voxel = 2;  ///< dt = (shortest voxel edge in box units) / this
    float iso = 0.5f;              ///< iso mode: the normalized threshold
    float termination = 0.99f;     ///< early ray termination at this opacity
    /// Clip box in normalized volume coordinates [0, 1]^3: x0, y0, z0, x1, y1, z1.
    std::array<float, 6> clip_box{0, 0, 0, 1, 1, 1};
    /// Clip plane nx, ny, nz, d in normalized coordinates: only points u with n . u <= d are
    /// drawn; a zero normal draws everything.
    std::array<float, 4> clip_plane{0, 0, 0, 0};
    /// dvr on the GPU: jump over 8^3 blocks in which the transfer function is transparent for
    /// every value (the image does not change: those samples add nothing).
    bool empty_space_skipping = true;
    /// dvr: classify ray segments with the preintegrated table (else each sample on its own).
    bool preintegrated = true;
    /// dvr: shade each sample's colour by its gradient (two-sided Lambert, 0.3 ambient): six more
    /// samples where the transfer function is not transparent.
    bool shading = false;
    /// Parses "x0,y0,z0,x1,y1,z1" (each in [0, 1], x0 <= x1, ...). Throws InvalidArgument.
    static std::array<float, 6> parse_clip_box(const std::string& text);
    /// Parses "nx,ny,nz,d". Throws InvalidArgument.
    static std::array<float, 4> parse_clip_plane(const std::string& text);
};

/// A 2D section of a volume normalized to [0, 1] (order 3, x fastest): plane `index` across
/// `axis` through the transfer function, opaque; across the image the lower of the other two
/// axes, up the image the higher (rows from the top). Throws InvalidArgument for an axis or
/// index outside the volume.
Image slice_image(const float* volume, const std::array<std::size_t, 3>& dims, std::size_t axis, std::size_t index,
                  const TransferFunction& tf);

}  // namespace tamr

namespace tamr {

/// The frame both ray casters compute from: camera basis, box half-extent and step, in box
/// units. Pixel (x, y) (y from the top) shoots from `eye` along
/// forward + ((x + 1/2) / w * 2 - 1) * tan_half * aspect * right + (1 - (y + 1/2) / h * 2) * tan_half * up.
struct RayFrame {
    std::array<float, 3> eye, forward, right, up;
    float tan_half = 0, aspect = 1;
    std::array<float, 3> half_extent;  ///< the box is [-half, half]
    float dt = 0;                      ///< sample spacing
    float step_scale = 1;              ///< dt in units of the shortest voxel edge (opacity correction)
    std::array<float, 3> clip_lo, clip_hi;  ///< the clip box in box units
};

/// The part [t0, t1] of a ray (origin eye, unit direction d) inside the clip box and on the kept
/// side of the clip plane; t1 <= t0 when it misses. The one definition both ray casters use.
std::array<float, 2> ray_interval(const RayFrame& frame, const RenderSettings& settings, const std::array<float, 3>& d);

RayFrame ray_frame(const RenderSettings& settings, const std::array<std::size_t, 3>& dims, const std::array<double, 3>& spacing);

}  // namespace tamr
