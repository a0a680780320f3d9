#include "tamr/render/lod_selection.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <queue>
#include <optional>
#include <unordered_map>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/lod_geometry.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {

namespace {


// Box-unit coordinates of a full-resolution voxel boundary (the box of render_types.hpp).
std::array<float, 3> to_box(const RayFrame& f, const Dims3& dims, const std::array<double, 3>& voxel) {
    std::array<float, 3> p;
    for (std::size_t n = 0; n < 3; ++n) p[n] = float(voxel[n] / double(dims[n]) * 2 * f.half_extent[n] - f.half_extent[n]);
    return p;
}

}  // namespace

std::vector<LodChoice> select_lod(const ContainerReader& reader, const LodOptions& o, const RenderSettings* view) {
    const ContainerHeader& h = reader.header();
    const bool by_error = o.by == LodOptions::By::feature_scale;
    if (by_error && h.lod_ranks.empty())
        throw InvalidArgument(reader.name() + " records no LOD errors: the feature scale needs a model-2 container "
                                              "(tamr compress --model global); choose a rank or a level instead");
    if (by_error && !(o.feature_scale >= 0)) throw InvalidArgument("the feature scale must be >= 0");
    const Octree& octree = reader.octree();
    if (o.by == LodOptions::By::level && o.level >= octree.level_count())
        throw InvalidArgument("level " + std::to_string(o.level) + " outside the octree's 0.." + std::to_string(octree.level_count() - 1));
    const std::uint32_t fixed_rank = std::uint32_t(o.rank == 0 ? h.rank : std::min<std::size_t>(o.rank, h.rank));
    std::optional<RayFrame> frame;
    if (view) frame = ray_frame(*view, octree.dims(), h.spacing);
    // A brick's bounding box in box units.
    const auto box_of = [&](const BrickId& b, std::array<float, 3>& a, std::array<float, 3>& c) {
        std::array<double, 3> lo, hi;
        for (std::size_t n = 0; n < 3; ++n) {
            const auto f = brick_fine_rows(octree, b.level, n, b.position[n]);
            lo[n] = double(f[0]), hi[n] = double(f[1]);
        }
        a = to_box(*frame, octree.dims(), lo), c = to_box(*frame, octree.dims(), hi);
    };
    // Alg. 15's "small on screen": the projected diameter of the brick's bounding sphere covers
    // fewer pixels than its voxels do, so refining it could not show more.
    const auto small_on_screen = [&](const BrickId& b) {
        if (!frame) return false;
        std::array<float, 3> a, c;
        box_of(b, a, c);
        double radius = 0, distance = 0;
        for (std::size_t n = 0; n < 3; ++n) {
            radius += 0.25 * double(c[n] - a[n]) * double(c[n] - a[n]);
            const double centre = 0.5 * double(a[n] + c[n]) - double(frame->eye[n]);
            distance += centre * centre;
        }
        radius = std::sqrt(radius), distance = std::max(std::sqrt(distance), 1e-6);
        const double pixels = 2 * radius / (distance * double(frame->tan_half)) * 0.5 * double(view->height);
        return pixels < o.pixels_per_voxel * double(octree.inner()) * std::sqrt(3.0);
    };
    // Culling: the box, grown by two fine voxels (gradients and trilinear samples reach past the
    // rays), entirely outside the clip box, on the cut side of the clip plane, or outside one
    // of the frustum's planes.
    const auto culled = [&](const BrickId& b) {
        if (!frame || !o.cull) return false;
        std::array<float, 3> a, c;
        box_of(b, a, c);
        for (std::size_t n = 0; n < 3; ++n) {
            const float margin = 2 * 2 * frame->half_extent[n] / float(octree.dims()[n]);
            a[n] -= margin, c[n] += margin;
            if (c[n] < frame->clip_lo[n] || a[n] > frame->clip_hi[n]) return true;
        }
        std::array<std::array<float, 3>, 8> corners;
        for (std::size_t k = 0; k < 8; ++k)
            for (std::size_t n = 0; n < 3; ++n) corners[k][n] = (k >> n) & 1 ? c[n] : a[n];
        const auto all_outside = [&](auto&& distance) {
            for (const auto& q : corners)
                if (distance(q) <= 0) return false;
            return true;
        };
        const auto& plane = view->clip_plane;
        if (plane[0] != 0 || plane[1] != 0 || plane[2] != 0) {
            const bool cut = all_outside([&](const std::array<float, 3>& q) {
                double d = -double(plane[3]);
                for (std::size_t n = 0; n < 3; ++n) d += double(plane[n]) * (double(q[n]) + frame->half_extent[n]) / (2.0 * frame->half_extent[n]);
                return d;
            });
            if (cut) return true;
        }
        const auto camera = [&](const std::array<float, 3>& q, double& x, double& y, double& z) {
            x = y = z = 0;
            for (std::size_t n = 0; n < 3; ++n) {
                const double v = double(q[n] - frame->eye[n]);
                x += v * frame->right[n], y += v * frame->up[n], z += v * frame->forward[n];
            }
        };
        const double tx = double(frame->tan_half) * double(frame->aspect), ty = double(frame->tan_half);
        for (int side = 0; side < 5; ++side) {
            const bool out = all_outside([&](const std::array<float, 3>& q) {
                double x, y, z;
                camera(q, x, y, z);
                switch (side) {
                    case 0: return x - z * tx;
                    case 1: return -x - z * tx;
                    case 2: return y - z * ty;
                    case 3: return -y - z * ty;
                    default: return -z;
                }
            });
            if (out) return true;
        }
        return false;
    };
    const std::size_t ranks = h.lod_ranks.size();
    // A brick's verdict: whether it is used as it is, and at which rank.
    struct Candidate {
        BrickId brick;
        std::uint32_t rank = 0;
        bool refine = false;
        double priority = 0;
        // Coarse bricks first, then (feature scale) the larger error: under a budget the
        // refinement spreads over the volume level by level instead of filling one corner.
        bool operator<(const Candidate& other) const {
            return brick.level != other.brick.level ? brick.level < other.brick.level : priority < other.priority;
        }
    };
    const auto judge = [&](const BrickId& b) {
        Candidate c{b, fixed_rank, false, 0};
        bool keep = false;
        if (o.by == LodOptions::By::level) {
            keep = b.level == o.level;
        } else if (o.by == LodOptions::By::rank) {
            keep = small_on_screen(b);
        } else {
            const BrickEntry& e = reader.entry(b);
            std::size_t meets = ranks;
            for (std::size_t r = 0; r < ranks; ++r)
                if (e.lod_errors[r] <= o.feature_scale) {
                    meets = r;
                    break;
                }
            c.rank = meets < ranks ? std::min<std::uint32_t>(h.lod_ranks[meets], h.rank) : h.rank;
            keep = meets == 0 || (meets < ranks && small_on_screen(b));
            c.priority = double(e.lod_errors[0]);
        }
        c.refine = b.level > 0 && !keep;
        return c;
    };
    std::vector<LodChoice> out;
    std::priority_queue<Candidate> queue;
    const BrickId root{static_cast<std::uint32_t>(octree.level_count() - 1), {0, 0, 0}};
    if (!culled(root)) queue.push(judge(root));
    std::size_t count = queue.size();  // bricks chosen or queued: the budget test
    while (!queue.empty()) {
        const Candidate c = queue.top();
        queue.pop();
        std::vector<BrickId> children;
        if (c.refine)
            for (const BrickId& child : octree.children(c.brick))
                if (!culled(child)) children.push_back(child);
        if (!c.refine || count - 1 + children.size() > o.max_bricks) {
            out.push_back({c.brick, c.rank});
            continue;
        }
        count = count - 1 + children.size();
        for (const BrickId& child : children) queue.push(judge(child));
    }
    return out;
}

Tensor<float> compose_lod(const ContainerReader& reader, const std::vector<LodChoice>& choices) {
    const Octree& octree = reader.octree();
    const Dims3& d = octree.dims();
    Tensor<float> out(Shape{d[0], d[1], d[2]});
    const std::size_t size = octree.brick_size(), cube_size = size * size * size;
    ScopedBlasThreads single(1);
    // Every chosen brick decoded, then its border facing each chosen neighbour of its level taken
    // from that neighbour's inner samples (stitched aprons, as the atlas renderer does; a coded
    // brick's own border is only fitted: docs/decisions.md, "Coded borders").
    // All cubes at once: (size / inner)^3 of the output on top of it (1.33 at 44^3 coded bricks).
    const std::unique_ptr<float[]> storage(new float[choices.size() * cube_size]);  // every value written
    float* const cubes_data = storage.get();
    std::unordered_map<std::uint64_t, std::size_t> chosen;
    for (std::size_t i = 0; i < choices.size(); ++i) chosen.emplace(octree.node_id(choices[i].brick), i);
    default_thread_pool().parallel_for(choices.size(), [&](std::size_t i) {
        decode_brick_into(reader, octree.node_id(choices[i].brick), choices[i].rank, cubes_data + i * cube_size);
    });
    default_thread_pool().parallel_for(choices.size(), [&](std::size_t i) {
        if (octree.border() == 0) return;
        float* mine = cubes_data + i * cube_size;
        for_each_neighbour(octree, choices[i].brick, [&](const std::array<int, 3>& direction, const BrickId& other) {
            const auto it = chosen.find(octree.node_id(other));
            if (it == chosen.end()) return;
            // Reads the neighbour's inner samples only, which no task writes.
            const float* theirs = cubes_data + it->second * cube_size;
            const ApronCopy c = apron_copy(octree, direction);
            for (std::size_t z = 0; z < c.extent[2]; ++z)
                for (std::size_t y = 0; y < c.extent[1]; ++y)
                    std::copy_n(theirs + c.from[0] + size * (c.from[1] + y + size * (c.from[2] + z)), c.extent[0],
                                mine + c.to[0] + size * (c.to[1] + y + size * (c.to[2] + z)));
        });
    });
    default_thread_pool().parallel_for(choices.size(), [&](std::size_t i) {
        const BrickId& b = choices[i].brick;
        const float* cube = cubes_data + i * cube_size;
        // The taps of the LOD errors (lod_taps), shifted from block rows to rows of the decoded
        // cube, which starts at the stored origin (inner - border, not clamped).
        const auto origin = octree.stored_origin(b);
        std::array<LodTaps, 3> taps;
        std::array<std::array<std::size_t, 2>, 3> f;
        for (std::size_t n = 0; n < 3; ++n) {
            taps[n] = lod_taps(octree, b.level, n, b.position[n]);
            f[n] = taps[n].fine;
            const auto shift = std::int64_t(taps[n].block_first) - origin[n];
            for (auto* rows : {&taps[n].lo, &taps[n].hi})
                for (std::size_t& r : *rows) r = std::size_t(std::int64_t(r) + shift);
        }
        const auto& i0 = [&] { return std::array{&taps[0].lo, &taps[1].lo, &taps[2].lo}; }();
        const auto& i1 = [&] { return std::array{&taps[0].hi, &taps[1].hi, &taps[2].hi}; }();
        const auto cube_at = [&](std::size_t x, std::size_t y, std::size_t z) { return cube[x + size * (y + size * z)]; };
        for (std::size_t z = 0; z < i0[2]->size(); ++z)
            for (std::size_t y = 0; y < i0[1]->size(); ++y)
                for (std::size_t x = 0; x < i0[0]->size(); ++x) {
                    const float wx = float(taps[0].weight[x]), wy = float(taps[1].weight[y]), wz = float(taps[2].weight[z]);
                    const std::size_t x0 = (*i0[0])[x], x1 = (*i1[0])[x];
                    const auto lerp_x = [&](std::size_t yy, std::size_t zz) {
                        return cube_at(x0, yy, zz) + wx * (cube_at(x1, yy, zz) - cube_at(x0, yy, zz));
                    };
                    const std::size_t y0 = (*i0[1])[y], y1 = (*i1[1])[y], z0 = (*i0[2])[z], z1 = (*i1[2])[z];
                    const float c0 = lerp_x(y0, z0) + wy * (lerp_x(y1, z0) - lerp_x(y0, z0));
                    const float c1 = lerp_x(y0, z1) + wy * (lerp_x(y1, z1) - lerp_x(y0, z1));
                    out(f[0][0] + x, f[1][0] + y, f[2][0] + z) = c0 + wz * (c1 - c0);
                }
    });
    return out;
}

std::vector<ScreenLine> brick_box_lines(const ContainerReader& reader, const std::vector<LodChoice>& choices, const RenderSettings& s) {
    const Octree& octree = reader.octree();
    const RayFrame f = ray_frame(s, octree.dims(), reader.header().spacing);
    std::uint32_t lo = ~0u, hi = 0;
    for (const LodChoice& c : choices) lo = std::min(lo, c.rank), hi = std::max(hi, c.rank);
    const auto project = [&](const std::array<float, 3>& p, std::array<float, 2>& out) {
        double v[3], z = 0, x = 0, y = 0;
        for (std::size_t n = 0; n < 3; ++n) v[n] = double(p[n] - f.eye[n]);
        for (std::size_t n = 0; n < 3; ++n) z += v[n] * f.forward[n], x += v[n] * f.right[n], y += v[n] * f.up[n];
        if (z < 1e-3) return false;
        out = {float((x / (z * f.tan_half * f.aspect) + 1) * 0.5 * double(s.width)), float((1 - y / (z * f.tan_half)) * 0.5 * double(s.height))};
        return true;
    };
    std::vector<ScreenLine> lines;
    for (const LodChoice& c : choices) {
        const float t = hi > lo ? float(c.rank - lo) / float(hi - lo) : 1.f;
        const std::array<float, 3> rgb{std::max(0.f, 1 - 2 * t), t < 0.5f ? 2 * t : 2 - 2 * t, std::max(0.f, 2 * t - 1)};
        std::array<double, 3> a, b;
        for (std::size_t n = 0; n < 3; ++n) {
            const auto r = brick_fine_rows(octree, c.brick.level, n, c.brick.position[n]);
            a[n] = double(r[0]), b[n] = double(r[1]);
        }
        for (int edge = 0; edge < 12; ++edge) {
            // Edge `edge` runs along axis edge / 4; the other two axes pick a corner.
            const int axis = edge / 4, u = (axis + 1) % 3, v = (axis + 2) % 3;
            std::array<double, 3> p0, p1;
            p0[axis] = a[axis], p1[axis] = b[axis];
            p0[u] = p1[u] = edge & 1 ? b[u] : a[u];
            p0[v] = p1[v] = edge & 2 ? b[v] : a[v];
            ScreenLine line;
            line.rgb = rgb;
            if (project(to_box(f, octree.dims(), p0), line.a) && project(to_box(f, octree.dims(), p1), line.b)) lines.push_back(line);
        }
    }
    return lines;
}

void draw_brick_boxes(Image& image, const ContainerReader& reader, const std::vector<LodChoice>& choices, const RenderSettings& s) {
    for (const ScreenLine& l : brick_box_lines(reader, choices, s)) {
        const double x0 = l.a[0], y0 = l.a[1], x1 = l.b[0], y1 = l.b[1];
        const int steps = int(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))) + 1;
        for (int k = 0; k <= steps && steps < 100000; ++k) {
            const double x = x0 + (x1 - x0) * k / steps, y = y0 + (y1 - y0) * k / steps;
            if (x < 0 || y < 0 || x >= double(image.width) || y >= double(image.height)) continue;
            std::uint8_t* px = image.rgba.data() + 4 * (std::size_t(x) + image.width * std::size_t(y));
            for (int ch = 0; ch < 3; ++ch) px[ch] = static_cast<std::uint8_t>(l.rgb[std::size_t(ch)] * 255.f + 0.5f);
            px[3] = 255;
        }
    }
}

}  // namespace tamr
