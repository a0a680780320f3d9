#include "raycast_pass.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "gl_program.hpp"
#include "raycast_shader.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/timer.hpp"

namespace tamr::detail {

RaycastPass::RaycastPass(const char* sampling, const char* what) { program_ = compile_compute(raycast_shader(sampling), what); }

RaycastPass::~RaycastPass() {
    if (tf_) glDeleteTextures(1, &tf_);
    if (preintegrated_) glDeleteTextures(1, &preintegrated_);
    if (target_) glDeleteTextures(1, &target_);
    if (program_) glDeleteProgram(program_);
}

std::vector<std::uint8_t> RaycastPass::occupancy(const RenderSettings& s, const std::vector<float>& lo, const std::vector<float>& hi) {
    std::vector<std::uint8_t> occupied(lo.size(), 1);
    if (s.mode != RenderMode::dvr || !s.empty_space_skipping) return occupied;
    const std::size_t last = s.tf.table.size() - 1;
    const auto index = [&](float v) { return std::clamp(v, 0.f, 1.f) * float(last); };
    for (std::size_t b = 0; b < occupied.size(); ++b) {
        if (lo[b] > hi[b]) {  // nothing there
            occupied[b] = 0;
            continue;
        }
        const std::size_t i0 = static_cast<std::size_t>(std::floor(index(lo[b])));
        const std::size_t i1 = std::min(last, static_cast<std::size_t>(std::ceil(index(hi[b]))));
        bool any = false;
        for (std::size_t i = i0; i <= i1 && !any; ++i) any = s.tf.table[i][3] > 0;
        occupied[b] = any;
    }
    return occupied;
}

Image RaycastPass::run(const RayFrame& f, const RenderSettings& s, const std::array<std::size_t, 3>& dims, std::size_t block_size,
                       double* ms) {
    dispatch(f, s, dims, block_size, ms);
    return read_back();
}

Image RaycastPass::read_back() const {
    Image image{target_w_, target_h_, std::vector<std::uint8_t>(4 * target_w_ * target_h_)};
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glGetTextureImage(target_, 0, GL_RGBA, GL_UNSIGNED_BYTE, GLsizei(image.rgba.size()), image.rgba.data());
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) throw Error("ray caster: GL error " + std::to_string(e) + " while reading the image");
    return image;
}

unsigned RaycastPass::dispatch(const RayFrame& f, const RenderSettings& s, const std::array<std::size_t, 3>& dims,
                               std::size_t block_size, double* ms) {
    if (!target_ || target_w_ != s.width || target_h_ != s.height) {
        if (target_) glDeleteTextures(1, &target_);
        glCreateTextures(GL_TEXTURE_2D, 1, &target_);
        glTextureStorage2D(target_, 1, GL_RGBA8, GLsizei(s.width), GLsizei(s.height));
        target_w_ = s.width, target_h_ = s.height;
    }
    if (!tf_) {
        glCreateTextures(GL_TEXTURE_1D, 1, &tf_);
        glTextureStorage1D(tf_, 1, GL_RGBA32F, 256);
        glTextureParameteri(tf_, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        glTextureParameteri(tf_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTextureParameteri(tf_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    }
    glTextureSubImage1D(tf_, 0, 0, GLsizei(s.tf.table.size()), GL_RGBA, GL_FLOAT, s.tf.table.data());
    const bool preintegrated = s.mode == RenderMode::dvr && s.preintegrated;
    if (!preintegrated_) {
        const auto n = GLsizei(PreintegratedTable::kSize);
        glCreateTextures(GL_TEXTURE_2D, 1, &preintegrated_);
        glTextureStorage2D(preintegrated_, 1, GL_RGBA32F, n, n);
        glTextureParameteri(preintegrated_, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        glTextureParameteri(preintegrated_, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
        glTextureParameteri(preintegrated_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
        glTextureParameteri(preintegrated_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    }
    if (preintegrated && (table_step_ != f.step_scale || table_tf_ != s.tf.table)) {
        const PreintegratedTable table = PreintegratedTable::build(s.tf, f.step_scale);
        const auto n = GLsizei(PreintegratedTable::kSize);
        glTextureSubImage2D(preintegrated_, 0, 0, 0, n, n, GL_RGBA, GL_FLOAT, table.rgba.data());
        table_step_ = f.step_scale, table_tf_ = s.tf.table;
    }
    glUseProgram(program_);
    const auto loc = [&](const char* name) { return glGetUniformLocation(program_, name); };
    glUniform3fv(loc("eye"), 1, f.eye.data());
    glUniform3fv(loc("fwd"), 1, f.forward.data());
    glUniform3fv(loc("right_v"), 1, f.right.data());
    glUniform3fv(loc("up_v"), 1, f.up.data());
    glUniform3fv(loc("half_extent"), 1, f.half_extent.data());
    glUniform3fv(loc("clip_lo"), 1, f.clip_lo.data());
    glUniform3fv(loc("clip_hi"), 1, f.clip_hi.data());
    glUniform4fv(loc("clip_plane"), 1, s.clip_plane.data());
    glUniform1f(loc("tan_half"), f.tan_half);
    glUniform1f(loc("aspect"), f.aspect);
    glUniform1f(loc("dt"), f.dt);
    glUniform1f(loc("step_scale"), f.step_scale);
    glUniform1f(loc("iso_value"), s.iso);
    glUniform1f(loc("termination"), s.termination);
    glUniform1i(loc("mode"), static_cast<int>(s.mode));
    glUniform2i(loc("size"), GLint(s.width), GLint(s.height));
    glUniform3i(loc("dims"), GLint(dims[0]), GLint(dims[1]), GLint(dims[2]));
    glUniform1i(loc("skipping"), s.mode == RenderMode::dvr && s.empty_space_skipping ? 1 : 0);
    glUniform1i(loc("block_size"), GLint(block_size));
    glUniform1i(loc("use_preintegrated"), preintegrated ? 1 : 0);
    glUniform1i(loc("shading"), s.shading ? 1 : 0);
    glBindTextureUnit(1, tf_);
    glBindTextureUnit(4, preintegrated_);
    glBindImageTexture(0, target_, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
    Stopwatch watch;
    glDispatchCompute(GLuint((s.width + 7) / 8), GLuint((s.height + 7) / 8), 1);
    glMemoryBarrier(GL_TEXTURE_UPDATE_BARRIER_BIT);
    glFinish();
    // The wall clock to completion: llvmpipe's timer queries report next to nothing, and on a
    // GPU the two agree once glFinish has returned.
    if (ms) *ms = watch.seconds() * 1e3;
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) throw Error("ray caster: GL error " + std::to_string(e) + " while rendering");
    return target_;
}

}  // namespace tamr::detail
