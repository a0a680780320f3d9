#pragma once
// Internal to module render: one ray casting dispatch of the shader in raycast_shader.hpp —
// the program, the transfer-function texture, the image target and its read-back — shared by
// GlRaycaster (one texture) and VolumeRenderer (the brick atlas), which bind their sampling
// textures before run().
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tamr/render/render_types.hpp"

namespace tamr::detail {

class RaycastPass {
public:
    /// Compiles the loop with `sampling` (GLSL that defines sample_at). Throws Error.
    RaycastPass(const char* sampling, const char* what);
    ~RaycastPass();
    RaycastPass(const RaycastPass&) = delete;
    RaycastPass& operator=(const RaycastPass&) = delete;

    unsigned program() const { return program_; }
    /// Per block of `block_size` voxels with value range [lo, hi] (normalized): 1 unless the
    /// transfer function is transparent over the whole range (linear interpolation of the table
    /// counts the entries around it). All ones unless dvr with skipping.
    static std::vector<std::uint8_t> occupancy(const RenderSettings& s, const std::vector<float>& lo, const std::vector<float>& hi);
    /// Renders with the program bound and the caller's textures bound (occupancy on unit 2) and
    /// reads the image back. `ms`: the dispatch, wall clock to completion (glFinish).
    Image run(const RayFrame& frame, const RenderSettings& s, const std::array<std::size_t, 3>& dims, std::size_t block_size,
              double* ms);
    /// The same without the read-back: the image stays in the returned RGBA8 texture (rows
    /// from the top), valid until the next dispatch.
    unsigned dispatch(const RayFrame& frame, const RenderSettings& s, const std::array<std::size_t, 3>& dims, std::size_t block_size,
                      double* ms);
    /// The last dispatch's image.
    Image read_back() const;

private:
    unsigned program_ = 0, tf_ = 0, target_ = 0, preintegrated_ = 0;
    // The transfer function and step the preintegrated table was built for.
    std::vector<std::array<float, 4>> table_tf_;
    float table_step_ = -1;
    std::size_t target_w_ = 0, target_h_ = 0;
};

}  // namespace tamr::detail
