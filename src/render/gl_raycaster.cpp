#include "tamr/render/gl_raycaster.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/core/timer.hpp"

namespace tamr {

namespace {

// The same loop as render_cpu(), in GLSL 4.50.
const char* kShader = R"(#version 450
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba8, binding = 0) uniform writeonly image2D target;
layout(binding = 0) uniform sampler3D volume;
layout(binding = 1) uniform sampler1D tf;
uniform vec3 eye, fwd, right_v, up_v, half_extent, clip_lo, clip_hi;
uniform vec4 clip_plane;
uniform float tan_half, aspect, dt, step_scale, iso_value, termination;
uniform int mode;  // 0 dvr, 1 mip, 2 iso, 3 normals
uniform ivec2 size;
uniform ivec3 dims;
layout(binding = 2) uniform usampler3D occupancy;  // per 8^3 block: 1 where the TF is not transparent
uniform int skipping;

// The parameter where the ray leaves the 8^3 block that holds p (box units).
float block_exit(vec3 p, vec3 d) {
    vec3 u = (p + half_extent) / (2.0 * half_extent) * vec3(dims) / 8.0;  // block coordinates
    vec3 cell = floor(u);
    vec3 next = cell + step(vec3(0.0), d);                                 // the face ahead per axis
    vec3 tb = (next - u) * 8.0 / vec3(dims) * (2.0 * half_extent) / d;     // parameter to reach it
    tb = mix(tb, vec3(1e30), equal(d, vec3(0.0)));
    return min(min(tb.x, tb.y), tb.z);
}

float sample_at(vec3 p) { return texture(volume, (p + half_extent) / (2.0 * half_extent)).r; }

vec4 shade_hit(vec3 p, vec3 d, bool as_normal) {
    vec3 g;
    for (int n = 0; n < 3; ++n) {
        vec3 h = vec3(0.0);
        h[n] = 2.0 * half_extent[n] / float(dims[n]);
        g[n] = sample_at(p + h) - sample_at(p - h);
    }
    float gl = length(g);
    vec3 nrm = gl > 0.0 ? -g / gl : vec3(0.0);
    if (as_normal) return vec4(0.5 + 0.5 * nrm, 1.0);
    float shade = 0.2 + 0.8 * max(0.0, -dot(nrm, d));
    return vec4(shade * vec3(0.95, 0.9, 0.8), 1.0);
}

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (px.x >= size.x || px.y >= size.y) return;
    float sx = (float(px.x) + 0.5) / float(size.x) * 2.0 - 1.0;
    float sy = 1.0 - (float(px.y) + 0.5) / float(size.y) * 2.0;
    vec3 d = normalize(fwd + sx * tan_half * aspect * right_v + sy * tan_half * up_v);
    // ray_interval() of render_types.cpp: the clip box, then the clip plane.
    vec3 inv = 1.0 / d;
    vec3 a = (clip_lo - eye) * inv, b = (clip_hi - eye) * inv;
    vec3 lo = min(a, b), hi = max(a, b);
    float t0 = max(max(lo.x, lo.y), max(lo.z, 0.0)), t1 = min(min(hi.x, hi.y), hi.z);
    if (clip_plane.xyz != vec3(0.0)) {
        float pa = dot(clip_plane.xyz, (eye + half_extent) / (2.0 * half_extent));
        float pb = dot(clip_plane.xyz, d / (2.0 * half_extent));
        if (pb > 0.0) t1 = min(t1, (clip_plane.w - pa) / pb);
        else if (pb < 0.0) t0 = max(t0, (clip_plane.w - pa) / pb);
        else if (pa > clip_plane.w) t1 = t0;
    }
    vec4 c = vec4(0.0);
    if (t1 > t0) {
        float previous = 0.0;
        for (int k = 0;; ++k) {
            float t = t0 + (float(k) + 0.5) * dt;
            if (t >= t1) break;
            if (mode == 0 && skipping != 0) {
                vec3 p = eye + t * d;
                ivec3 block = clamp(ivec3((p + half_extent) / (2.0 * half_extent) * vec3(dims) / 8.0), ivec3(0),
                                    textureSize(occupancy, 0) - 1);
                if (texelFetch(occupancy, block, 0).r == 0u) {
                    // Every sample in this block adds nothing: continue at the first one past it.
                    int next = int(ceil((t + block_exit(p, d) - t0) / dt - 0.5));
                    k = max(k, next - 1);
                    continue;
                }
            }
            float v = sample_at(eye + t * d);
            if (mode == 0) {
                vec4 e = texture(tf, (clamp(v, 0.0, 1.0) * 255.0 + 0.5) / 256.0);
                float alpha = 1.0 - pow(1.0 - min(e.a, 0.9999), step_scale);
                c.rgb += (1.0 - c.a) * alpha * e.rgb;
                c.a += (1.0 - c.a) * alpha;
                if (c.a >= termination) break;
            } else if (mode == 1) {
                c.r = max(c.r, v);
            } else if (v >= iso_value) {
                float t_hit = k == 0 ? t : t - dt * (v - iso_value) / max(v - previous, 1e-6);
                c = shade_hit(eye + t_hit * d, d, mode == 3);
                break;
            }
            previous = v;
        }
        if (mode == 1) c = vec4(c.rrr, 1.0);
    }
    imageStore(target, px, clamp(c, 0.0, 1.0));
}
)";

}  // namespace

GlRaycaster::GlRaycaster(GlContext& context) : context_(context) {
    context_.make_current();
    const GLuint shader = glCreateShader(GL_COMPUTE_SHADER);
    glShaderSource(shader, 1, &kShader, nullptr);
    glCompileShader(shader);
    GLint ok = 0;
    glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[4096];
        glGetShaderInfoLog(shader, sizeof log, nullptr, log);
        glDeleteShader(shader);
        throw Error(std::string("ray caster: the compute shader does not compile: ") + log);
    }
    program_ = glCreateProgram();
    glAttachShader(program_, shader);
    glLinkProgram(program_);
    glDeleteShader(shader);
    glGetProgramiv(program_, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[4096];
        glGetProgramInfoLog(program_, sizeof log, nullptr, log);
        throw Error(std::string("ray caster: the program does not link: ") + log);
    }
    glCreateQueries(GL_TIME_ELAPSED, 1, &query_);
}

GlRaycaster::~GlRaycaster() {
    context_.make_current();
    if (volume_) glDeleteTextures(1, &volume_);
    if (tf_) glDeleteTextures(1, &tf_);
    if (target_) glDeleteTextures(1, &target_);
    if (query_) glDeleteQueries(1, &query_);
    if (occupancy_) glDeleteTextures(1, &occupancy_);
    if (program_) glDeleteProgram(program_);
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
    if (!target_ || target_w_ != s.width || target_h_ != s.height) {
        if (target_) glDeleteTextures(1, &target_);
        glCreateTextures(GL_TEXTURE_2D, 1, &target_);
        glTextureStorage2D(target_, 1, GL_RGBA8, GLsizei(s.width), GLsizei(s.height));
        target_w_ = s.width, target_h_ = s.height;
    }
    if (!tf_) glCreateTextures(GL_TEXTURE_1D, 1, &tf_), glTextureStorage1D(tf_, 1, GL_RGBA32F, 256);
    glTextureSubImage1D(tf_, 0, 0, GLsizei(s.tf.table.size()), GL_RGBA, GL_FLOAT, s.tf.table.data());
    glTextureParameteri(tf_, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTextureParameteri(tf_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(tf_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    // Occupancy for this transfer function: a block is empty when alpha is zero over its whole
    // value range (the table is interpolated linearly, so the entries around the range count).
    std::vector<std::uint8_t> occupied(block_min_.size(), 1);
    if (s.mode == RenderMode::dvr && s.empty_space_skipping) {
        const std::size_t last = s.tf.table.size() - 1;
        for (std::size_t b = 0; b < occupied.size(); ++b) {
            const auto index = [&](float v) { return std::clamp(v, 0.f, 1.f) * float(last); };
            const std::size_t i0 = static_cast<std::size_t>(std::floor(index(block_min_[b])));
            const std::size_t i1 = std::min(last, static_cast<std::size_t>(std::ceil(index(block_max_[b]))));
            bool any = false;
            for (std::size_t i = i0; i <= i1 && !any; ++i) any = s.tf.table[i][3] > 0;
            occupied[b] = any;
        }
    }
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage3D(occupancy_, 0, 0, 0, 0, GLsizei(blocks_[0]), GLsizei(blocks_[1]), GLsizei(blocks_[2]), GL_RED_INTEGER,
                        GL_UNSIGNED_BYTE, occupied.data());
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
    glUniform3i(loc("dims"), GLint(dims_[0]), GLint(dims_[1]), GLint(dims_[2]));
    glUniform1i(loc("skipping"), s.mode == RenderMode::dvr && s.empty_space_skipping ? 1 : 0);
    glBindTextureUnit(2, occupancy_);
    glBindTextureUnit(0, volume_);
    glBindTextureUnit(1, tf_);
    glBindImageTexture(0, target_, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
    Stopwatch watch;
    glBeginQuery(GL_TIME_ELAPSED, query_);
    glDispatchCompute(GLuint((s.width + 7) / 8), GLuint((s.height + 7) / 8), 1);
    glEndQuery(GL_TIME_ELAPSED);
    glMemoryBarrier(GL_TEXTURE_UPDATE_BARRIER_BIT);
    glFinish();
    const double wall_ms = watch.seconds() * 1e3;
    Image image{s.width, s.height, std::vector<std::uint8_t>(4 * s.width * s.height)};
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glGetTextureImage(target_, 0, GL_RGBA, GL_UNSIGNED_BYTE, GLsizei(image.rgba.size()), image.rgba.data());
    GLuint64 ns = 0;
    glGetQueryObjectui64v(query_, GL_QUERY_RESULT, &ns);
    // The wall clock to completion: llvmpipe's timer queries report next to nothing, and on a
    // GPU the two agree once glFinish has returned.
    (void)ns;
    last_ms_ = wall_ms;
    if (const GLenum e = glGetError(); e != GL_NO_ERROR) throw Error("ray caster: GL error " + std::to_string(e) + " while rendering");
    return image;
}

}  // namespace tamr
