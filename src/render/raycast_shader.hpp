#pragma once
// Internal to module render: the ray casting loop of render_cpu() in GLSL 4.50, shared by the
// ray caster over one texture (GlRaycaster) and the one over the brick atlas (VolumeRenderer):
// each supplies `float sample_at(vec3 p)` (p in box units) between the head and the loop.
#include <string>

namespace tamr::detail {

// The same loop as render_cpu(), in GLSL 4.50.
inline const char* kRaycastHead = R"(#version 450
layout(local_size_x = 8, local_size_y = 8) in;
layout(rgba8, binding = 0) uniform writeonly image2D target;
layout(binding = 1) uniform sampler1D tf;
layout(binding = 4) uniform sampler2D preintegrated;  // (front, back) -> segment colour and opacity
uniform int use_preintegrated;
uniform int shading;  // dvr: gradient shading
uniform vec3 eye, fwd, right_v, up_v, half_extent, clip_lo, clip_hi;
uniform vec4 clip_plane;
uniform float tan_half, aspect, dt, step_scale, iso_value, termination;
uniform int mode;  // 0 dvr, 1 mip, 2 iso, 3 normals
uniform ivec2 size;
uniform ivec3 dims;
layout(binding = 2) uniform usampler3D occupancy;  // per block: 1 where the TF is not transparent
uniform int skipping, block_size;  // block edge in voxels of dims

// The parameter where the ray leaves the block that holds p (box units).
float block_exit(vec3 p, vec3 d) {
    vec3 u = (p + half_extent) / (2.0 * half_extent) * vec3(dims) / float(block_size);  // block coordinates
    vec3 cell = floor(u);
    vec3 next = cell + step(vec3(0.0), d);                                 // the face ahead per axis
    vec3 tb = (next - u) * float(block_size) / vec3(dims) * (2.0 * half_extent) / d;     // parameter to reach it
    tb = mix(tb, vec3(1e30), equal(d, vec3(0.0)));
    return min(min(tb.x, tb.y), tb.z);
}
)";

// Sampling of one float texture holding the whole volume (GlRaycaster).
inline const char* kRaycastTexture = R"(
layout(binding = 0) uniform sampler3D volume;
float sample_at(vec3 p) { return texture(volume, (p + half_extent) / (2.0 * half_extent)).r; }
)";

inline const char* kRaycastMain = R"(
// Central differences one full-resolution voxel apart.
vec3 gradient(vec3 p) {
    vec3 g;
    for (int n = 0; n < 3; ++n) {
        vec3 h = vec3(0.0);
        h[n] = 2.0 * half_extent[n] / float(dims[n]);
        g[n] = sample_at(p + h) - sample_at(p - h);
    }
    return g;
}

// dvr shading: two-sided Lambert with a 0.3 ambient; 1 where the gradient vanishes.
float dvr_shade(vec3 p, vec3 d) {
    vec3 g = gradient(p);
    float gl = length(g);
    return gl > 0.0 ? 0.3 + 0.7 * abs(dot(g / gl, d)) : 1.0;
}

vec4 shade_hit(vec3 p, vec3 d, bool as_normal) {
    vec3 g = gradient(p);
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
        bool resample = false;  // after a skip: the sample before this one was not taken
        for (int k = 0;; ++k) {
            float t = t0 + (float(k) + 0.5) * dt;
            if (t >= t1) break;
            if (mode == 0 && skipping != 0) {
                vec3 p = eye + t * d;
                ivec3 block = clamp(ivec3((p + half_extent) / (2.0 * half_extent) * vec3(dims) / float(block_size)), ivec3(0),
                                    textureSize(occupancy, 0) - 1);
                if (texelFetch(occupancy, block, 0).r == 0u) {
                    // Every sample in this block adds nothing: continue at the first one past it.
                    int next = int(ceil((t + block_exit(p, d) - t0) / dt - 0.5));
                    k = max(k, next - 1);
                    resample = true;
                    continue;
                }
            }
            float v = sample_at(eye + t * d);
            if (mode == 0) {
                vec4 e;
                float alpha;
                if (use_preintegrated != 0) {
                    // The segment from the previous sample (the first: from itself) to this one.
                    if (resample && k > 0) previous = sample_at(eye + (t0 + (float(k) - 0.5) * dt) * d);
                    float front = k == 0 ? v : previous;
                    e = texture(preintegrated, (vec2(clamp(front, 0.0, 1.0), clamp(v, 0.0, 1.0)) * 255.0 + 0.5) / 256.0);
                    alpha = e.a;
                } else {
                    e = texture(tf, (clamp(v, 0.0, 1.0) * 255.0 + 0.5) / 256.0);
                    alpha = 1.0 - pow(1.0 - min(e.a, 0.9999), step_scale);
                }
                resample = false;
                if (shading != 0 && alpha > 0.0) e.rgb *= dvr_shade(eye + t * d, d);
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

inline std::string raycast_shader(const char* sampling) { return std::string(kRaycastHead) + sampling + kRaycastMain; }

}  // namespace tamr::detail
