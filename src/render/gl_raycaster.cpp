#include "tamr/render/gl_raycaster.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "raycast_pass.hpp"
#include "raycast_shader.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/core/timer.hpp"

namespace tamr {

GlRaycaster::GlRaycaster(GlContext& context) : context_(context) {
    context_.make_current();
    pass_ = std::make_unique<detail::RaycastPass>(detail::kRaycastTexture, "ray caster");
}

GlRaycaster::~GlRaycaster() {
    context_.make_current();
    if (volume_) glDeleteTextures(1, &volume_);
    if (occupancy_) glDeleteTextures(1, &occupancy_);
    pass_.reset();
}

void GlRaycaster::upload(TensorView<const float> volume, const std::array<double, 3>& spacing) {
    if (volume.order() != 3 || !volume.is_contiguous()) throw InvalidArgument("ray caster: a contiguous order-3 volume");
    context_.make_current();
    if (volume_) glDeleteTextures(1, &volume_);
    glCreateTextures(GL_TEXTURE_3D, 1, &volume_);
    const auto w = GLsizei(volume.dim(0)), h = GLsizei(volume.dim(1)), d = GLsizei(volume.dim(2));
    glTextureStorage3D(volume_, 1, GL_R32F, w, h, d);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage3D(volume_, 0, 0, 0, 0, w, h, d, GL_RED, GL_FLOAT, volume.data());
    for (const GLenum wrap : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) glTextureParameteri(volume_, wrap, GL_CLAMP_TO_EDGE);
    glTextureParameteri(volume_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(volume_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    if (glGetError() != GL_NO_ERROR) throw Error("ray caster: the volume texture could not be created (too large for this GL?)");
    dims_ = {volume.dim(0), volume.dim(1), volume.dim(2)};
    spacing_ = spacing;
    // Min and max per 8^3 block, one voxel of margin (trilinear samples reach that far).
    for (std::size_t n = 0; n < 3; ++n) blocks_[n] = (dims_[n] + 7) / 8;
    block_min_.assign(blocks_[0] * blocks_[1] * blocks_[2], 1e30f);
    block_max_.assign(block_min_.size(), -1e30f);
    default_thread_pool().parallel_for(blocks_[2], [&](std::size_t bz) {
        for (std::size_t by = 0; by < blocks_[1]; ++by)
            for (std::size_t bx = 0; bx < blocks_[0]; ++bx) {
                const std::size_t b[3] = {bx, by, bz};
                std::size_t lo[3], hi[3];
                for (std::size_t n = 0; n < 3; ++n) lo[n] = b[n] * 8 > 0 ? b[n] * 8 - 1 : 0, hi[n] = std::min(dims_[n], b[n] * 8 + 9);
                float mn = 1e30f, mx = -1e30f;
                for (std::size_t z = lo[2]; z < hi[2]; ++z)
                    for (std::size_t y = lo[1]; y < hi[1]; ++y) {
                        const float* row = volume.data() + dims_[0] * (y + dims_[1] * z);
                        for (std::size_t x = lo[0]; x < hi[0]; ++x) mn = std::min(mn, row[x]), mx = std::max(mx, row[x]);
                    }
                const std::size_t at = bx + blocks_[0] * (by + blocks_[1] * bz);
                block_min_[at] = mn, block_max_[at] = mx;
            }
    });
    // The occupancy of those blocks under the transfer function: storage here, contents per render.
    if (occupancy_) glDeleteTextures(1, &occupancy_);
    glCreateTextures(GL_TEXTURE_3D, 1, &occupancy_);
    glTextureStorage3D(occupancy_, 1, GL_R8UI, GLsizei(blocks_[0]), GLsizei(blocks_[1]), GLsizei(blocks_[2]));
    glTextureParameteri(occupancy_, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTextureParameteri(occupancy_, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
}

Image GlRaycaster::render(const RenderSettings& s) {
    if (!volume_) throw InvalidArgument("ray caster: nothing uploaded to render");
    context_.make_current();
    const RayFrame f = ray_frame(s, dims_, spacing_);
    const std::vector<std::uint8_t> occupied = detail::RaycastPass::occupancy(s, block_min_, block_max_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage3D(occupancy_, 0, 0, 0, 0, GLsizei(blocks_[0]), GLsizei(blocks_[1]), GLsizei(blocks_[2]), GL_RED_INTEGER,
                        GL_UNSIGNED_BYTE, occupied.data());
    glBindTextureUnit(0, volume_);
    glBindTextureUnit(2, occupancy_);
    return pass_->run(f, s, dims_, 8, &last_ms_);
}

}  // namespace tamr
