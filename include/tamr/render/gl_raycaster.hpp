#pragma once
// The GPU ray caster (Sec. 7.5): one compute-shader invocation per pixel over a resident 3D
// texture, the definitions of render_types.hpp sample for sample (the reference is
// cpu_raycaster.hpp), over one float texture holding a volume in memory: for volumes that are
// not containers, and the reference of the brick-atlas renderer (volume_renderer.hpp), which
// shares its shader.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "tamr/render/gl_context.hpp"
#include "tamr/render/render_types.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

namespace detail {
class RaycastPass;
}

class GlRaycaster {
public:
    /// Compiles the shaders in the current context. Throws Error with the compiler's log.
    explicit GlRaycaster(GlContext& context);
    ~GlRaycaster();
    GlRaycaster(const GlRaycaster&) = delete;
    GlRaycaster& operator=(const GlRaycaster&) = delete;

    /// Uploads a volume of values normalized to [0, 1] (order 3, x fastest) as the texture to render.
    void upload(TensorView<const float> volume, const std::array<double, 3>& spacing);
    /// Renders and reads the image back. Throws InvalidArgument before an upload.
    Image render(const RenderSettings& settings);
    /// Milliseconds of the last render's dispatch, wall clock to its completion (glFinish).
    double last_render_ms() const { return last_ms_; }

private:
    GlContext& context_;
    std::unique_ptr<detail::RaycastPass> pass_;
    unsigned volume_ = 0, occupancy_ = 0;
    // Per 8^3 block (with a voxel of margin for the trilinear footprint): min and max value.
    std::vector<float> block_min_, block_max_;
    std::array<std::size_t, 3> blocks_{0, 0, 0};
    std::array<std::size_t, 3> dims_{0, 0, 0};
    std::array<double, 3> spacing_{1, 1, 1};
    double last_ms_ = 0;
};

}  // namespace tamr
