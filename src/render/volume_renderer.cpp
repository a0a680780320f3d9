#include "tamr/render/volume_renderer.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_set>

#include "raycast_pass.hpp"
#include "tamr/codec/brick_residual.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/hierarchy/lod_geometry.hpp"
#include "tamr/render/brick_atlas.hpp"
#include "tamr/render/gpu_reconstruct.hpp"
#include "tamr/store/payload_check.hpp"

namespace tamr {

namespace {

// Sampling through the page table (the header's step 5). The table holds, per cell of the
// finest brick grid, where its brick's samples are in the atlas: atlas = u * scale + offset
// for full-resolution coordinates u (scale = 2^-level; 0: nothing resident), clamped to
// [lo, hi], which is the slot shrunk by half a texel and the level's edge (lod_taps() clamps
// there). Three RGBA32F planes stacked in z: (offset, scale), lo, hi.
const char* kAtlasSampling = R"(
layout(binding = 0) uniform sampler3D atlas;
layout(binding = 3) uniform sampler3D page;
uniform ivec3 grid;
uniform int inner;
uniform vec3 inverse_atlas;
// The entry of the last cell sampled: a ray stays in one cell for many samples.
ivec3 cached_cell = ivec3(-1);
vec4 cached_map;
vec3 cached_lo, cached_hi;
float sample_at(vec3 p) {
    vec3 u = (p + half_extent) / (2.0 * half_extent) * vec3(dims);  // full-resolution voxel coordinates
    ivec3 cell = clamp(clamp(ivec3(floor(u)), ivec3(0), dims - 1) / inner, ivec3(0), grid - 1);
    if (cell != cached_cell) {
        cached_cell = cell;
        cached_map = texelFetch(page, cell, 0);
        cached_lo = texelFetch(page, cell + ivec3(0, 0, grid.z), 0).xyz;
        cached_hi = texelFetch(page, cell + ivec3(0, 0, 2 * grid.z), 0).xyz;
    }
    if (cached_map.w == 0.0) return 0.0;
    return texture(atlas, clamp(u * cached_map.w + cached_map.xyz, cached_lo, cached_hi) * inverse_atlas).r;
}
)";

struct Job {
    std::uint64_t key = 0, node = 0;
    std::uint32_t rank = 0;
};

// A brick the worker has read (and checked, parsed; on the CPU path decoded).
struct Loaded {
    Job job;
    std::exception_ptr error;
    bool constant = false;
    float value = 0;                        // a constant brick's value
    std::optional<BrickPayload> payload;    // GPU path (without a residual that applies)
    std::vector<std::uint16_t> voxels;      // CPU path, and bricks with a residual on the GPU path
    std::uint16_t min = 0, max = 0;         // with voxels: the decoded range
    double decode_ms = 0;                   // with voxels: this brick's decode
};

// Aprons from the neighbours (docs/decisions.md, "Stitched aprons"). A slot holds its brick with
// the border that lets trilinear samples cross the brick's inner edge, but that border is the
// brick's own reconstruction: a fixed-rank brick's approximation of its neighbours, a coded
// brick's border rows only fitted (they are not decomposed). Once a brick and a neighbour at its
// level are both resident, each one's border facing the other is copied from the other's inner
// samples, so samples across their face see the values the neighbour itself shows. A slot's
// range (for empty-space skipping) then also covers what it received: its own decoded range
// widened by each partner's own range (`own`, never widened), never by ranges passed on.
void stitch_aprons(BrickAtlas& atlas, const Octree& octree, std::uint64_t node, std::uint32_t slot, std::vector<std::uint16_t>& lo,
                   std::vector<std::uint16_t>& hi, const std::vector<std::uint16_t>& own_lo, const std::vector<std::uint16_t>& own_hi) {
    if (octree.border() == 0) return;
    for_each_neighbour(octree, octree.brick(node), [&](const std::array<int, 3>& d, const BrickId& other) {
        const auto there = atlas.cache().find_node(octree.node_id(other));
        if (!there || *there == slot) return;
        const ApronCopy mine = apron_copy(octree, d), theirs = apron_copy(octree, {-d[0], -d[1], -d[2]});
        atlas.copy(*there, mine.from, slot, mine.to, mine.extent);
        atlas.copy(slot, theirs.from, *there, theirs.to, theirs.extent);
        lo[slot] = std::min(lo[slot], own_lo[*there]), hi[slot] = std::max(hi[slot], own_hi[*there]);
        lo[*there] = std::min(lo[*there], own_lo[slot]), hi[*there] = std::max(hi[*there], own_hi[slot]);
    });
}

std::uint16_t to_code(double v, const ValueRange& r) {
    const double t = r.max > r.min ? (v - r.min) / (r.max - r.min) : 0.0;
    return static_cast<std::uint16_t>(std::clamp(t, 0.0, 1.0) * 65535.0 + 0.5);
}

}  // namespace

struct VolumeRenderer::Impl {
    GlContext& context;
    std::shared_ptr<const ContainerReader> reader;
    VolumeRendererOptions options;
    std::unique_ptr<BrickAtlas> atlas;
    std::unique_ptr<GpuReconstructor> gpu;
    std::unique_ptr<detail::RaycastPass> pass;
    unsigned page = 0, occupancy = 0;
    std::vector<std::uint16_t> slot_min, slot_max;  // what a slot shows (stitched borders included)
    std::vector<std::uint16_t> own_min, own_max;    // its own decoded range
    std::deque<Loaded> ready;  // loaded, waiting for a frame's budget

    // The loader: jobs in, loaded bricks out; `requested` holds the keys queued, loading or ready.
    std::thread worker;
    std::mutex mutex;
    std::condition_variable wake, arrived;
    std::deque<Job> queue;
    std::vector<Loaded> done;
    std::unordered_set<std::uint64_t> requested;
    bool stop = false;

    Impl(GlContext& c, std::shared_ptr<const ContainerReader> r, const VolumeRendererOptions& o)
        : context(c), reader(std::move(r)), options(o) {}

    void load(Loaded& out) const {
        const BrickEntry& e = reader->entry(out.job.node);
        if (e.is_constant()) {
            out.constant = true, out.value = e.constant;
            return;
        }
        if (options.upload == UploadPath::gpu) {
            // The payload points into the reader's mapping, which lives as long as the renderer.
            PayloadLimits limits;
            limits.max_edge = static_cast<std::uint32_t>(reader->octree().brick_size());
            limits.shells = out.job.rank;
            out.payload.emplace(BrickPayload::parse(reader->payload(out.job.node), reader->name() + " brick " + std::to_string(out.job.node), limits));
            check_payload_fits_entry(*reader, out.job.node, *out.payload);
            // A residual (the error-bounded mode) is decoded voxel by voxel on the CPU: the GPU
            // reconstructs the Tucker part alone, so such a brick's voxels are uploaded instead,
            // decoded from the payload parsed here (its entropy decoding not done twice).
            if (!residual_applies(*out.payload, out.job.rank)) return;
        }
        const std::size_t s = reader->octree().brick_size();
        out.voxels.resize(s * s * s);
        Stopwatch watch;
        if (out.payload) {
            decode_parsed_brick(*reader, out.job.node, *out.payload, out.job.rank, std::span(out.voxels));
            out.payload.reset();
        } else {
            decode_bricks(*reader, std::span(&out.job.node, 1), out.job.rank, std::span(out.voxels));
        }
        out.decode_ms = watch.seconds() * 1e3;
        const auto [lo, hi] = std::minmax_element(out.voxels.begin(), out.voxels.end());
        out.min = *lo, out.max = *hi;
    }

    void run_worker() {
        for (;;) {
            std::vector<Loaded> batch;
            {
                std::unique_lock lock(mutex);
                wake.wait(lock, [&] { return stop || !queue.empty(); });
                if (stop) return;
                while (!queue.empty() && batch.size() < std::max<std::size_t>(1, options.batch)) {
                    Loaded l;
                    l.job = queue.front();
                    batch.push_back(std::move(l));
                    queue.pop_front();
                }
            }
            default_thread_pool().parallel_for(batch.size(), [&](std::size_t i) {
                try {
                    load(batch[i]);
                } catch (...) {
                    batch[i].error = std::current_exception();
                }
            });
            {
                std::lock_guard lock(mutex);
                for (Loaded& l : batch) done.push_back(std::move(l));
            }
            arrived.notify_all();
        }
    }
};

VolumeRenderer::VolumeRenderer(GlContext& context, std::shared_ptr<const ContainerReader> reader, const VolumeRendererOptions& options)
    : impl_(std::make_unique<Impl>(context, std::move(reader), options)) {
    Impl& m = *impl_;
    if (!m.reader) throw InvalidArgument("volume renderer: no container");
    context.make_current();
    const Octree& octree = m.reader->octree();
    if (octree.level_count() > 32) throw InvalidArgument("volume renderer: more than 32 octree levels");
    if (m.options.upload == UploadPath::automatic) {
        const std::string& d = context.description();
        const bool software = d.find("llvmpipe") != std::string::npos || d.find("softpipe") != std::string::npos;
        m.options.upload = software ? UploadPath::cpu : UploadPath::gpu;
    }
    m.atlas = std::make_unique<BrickAtlas>(octree.brick_size(), options.gpu_budget_bytes, 1);
    if (m.options.upload == UploadPath::gpu) m.gpu = std::make_unique<GpuReconstructor>(*m.reader);
    m.pass = std::make_unique<detail::RaycastPass>(kAtlasSampling, "brick ray caster");
    m.slot_min.assign(m.atlas->cache().size(), 0);
    m.slot_max.assign(m.atlas->cache().size(), 0);
    m.own_min.assign(m.atlas->cache().size(), 0);
    m.own_max.assign(m.atlas->cache().size(), 0);
    const auto& grid = octree.grid(0);
    glCreateTextures(GL_TEXTURE_3D, 1, &m.page);
    glTextureStorage3D(m.page, 1, GL_RGBA32F, GLsizei(grid[0]), GLsizei(grid[1]), GLsizei(3 * grid[2]));
    glCreateTextures(GL_TEXTURE_3D, 1, &m.occupancy);
    glTextureStorage3D(m.occupancy, 1, GL_R8UI, GLsizei(grid[0]), GLsizei(grid[1]), GLsizei(grid[2]));
    for (unsigned t : {m.page, m.occupancy}) {
        glTextureParameteri(t, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTextureParameteri(t, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    }
    if (glGetError() != GL_NO_ERROR) throw Error("volume renderer: the page table could not be created");
    m.worker = std::thread([&m] { m.run_worker(); });
}

VolumeRenderer::~VolumeRenderer() {
    Impl& m = *impl_;
    {
        std::lock_guard lock(m.mutex);
        m.stop = true;
    }
    m.wake.notify_all();
    if (m.worker.joinable()) m.worker.join();
    m.context.make_current();
    for (unsigned t : {m.page, m.occupancy})
        if (t) glDeleteTextures(1, &t);
}

std::size_t VolumeRenderer::slots() const { return impl_->atlas->cache().size(); }

UploadPath VolumeRenderer::upload_path() const { return impl_->options.upload; }

Image VolumeRenderer::render(const RenderSettings& settings, const LodOptions& lod, bool converge) {
    render_to_texture(settings, lod, converge);
    return impl_->pass->read_back();
}

unsigned VolumeRenderer::render_to_texture(const RenderSettings& settings, const LodOptions& lod_options, bool converge) {
    Impl& m = *impl_;
    m.context.make_current();
    const ContainerReader& reader = *m.reader;
    const Octree& octree = reader.octree();
    SlotCache& cache = m.atlas->cache();
    stats_ = FrameStats{};
    Stopwatch watch;
    cache.begin_frame();

    // 1. Selection, within the atlas; coarse bricks first so the stand-ins arrive early.
    LodOptions lod = lod_options;
    lod.max_bricks = std::min(lod.max_bricks, cache.size());
    selection_ = select_lod(reader, lod, &settings);
    std::stable_sort(selection_.begin(), selection_.end(), [](const LodChoice& a, const LodChoice& b) { return a.brick.level > b.brick.level; });
    const auto key_of = [&](const LodChoice& c) {
        const std::uint64_t node = octree.node_id(c.brick);
        return SlotCache::key(node, reader.entry(node).is_constant() ? 0 : c.rank);
    };
    const std::uint64_t root_node = octree.total_bricks() - 1;
    std::vector<std::uint64_t> keys(selection_.size());
    for (std::size_t i = 0; i < selection_.size(); ++i) keys[i] = key_of(selection_[i]);
    {
        // Queued bricks this view no longer wants are dropped (not yet loading: no work lost).
        const std::unordered_set<std::uint64_t> wanted(keys.begin(), keys.end());
        std::lock_guard lock(m.mutex);
        std::erase_if(m.queue, [&](const Job& j) {
            if (wanted.count(j.key) || j.node == root_node) return false;
            m.requested.erase(j.key);
            return true;
        });
        // The root first when no rank of it is resident: the stand-in of every brick, so even
        // the first interactive frame shows the whole volume (that frame waits for it alone).
        if (!cache.find_node(root_node) && cache.size() > selection_.size()) {
            const std::uint64_t k = key_of(LodChoice{octree.brick(root_node), reader.header().rank});
            if (m.requested.insert(k).second) m.queue.push_front(Job{k, root_node, std::uint32_t(k & 0xffff)});
        }
        for (std::size_t i = 0; i < selection_.size(); ++i) {
            if (const auto slot = cache.find(keys[i])) {
                cache.touch(*slot);
            } else if (m.requested.insert(keys[i]).second) {
                m.queue.push_back(Job{keys[i], SlotCache::node_of(keys[i]), std::uint32_t(keys[i] & 0xffff)});
            }
        }
    }
    m.wake.notify_all();
    stats_.wanted = selection_.size();
    stats_.select_ms = watch.seconds() * 1e3;

    // 2-3. Loaded bricks into the cache, within the frame's budget (all of them when converging).
    const ValueRange& range = reader.header().range;
    double gpu_ms = 0, upload_ms = 0;
    const auto flush = [&] {
        if (!m.gpu || m.gpu->pending() == 0) return;
        double up = 0, ms = 0;
        stats_.uploaded_bytes += m.gpu->pending_bytes();
        for (const auto& r : m.gpu->run(*m.atlas, &up, &ms))
            m.slot_min[r.slot] = m.own_min[r.slot] = r.min, m.slot_max[r.slot] = m.own_max[r.slot] = r.max;
        upload_ms += up, gpu_ms += ms;
    };
    std::vector<std::pair<std::uint64_t, std::uint32_t>> inserted;  // node, slot
    const auto insert = [&](Loaded& l) {
        {
            std::lock_guard lock(m.mutex);
            m.requested.erase(l.job.key);
        }
        if (l.error) std::rethrow_exception(l.error);
        const auto slot = cache.allocate(l.job.key);
        if (!slot) return false;  // every slot is this frame's: drop it (asked for again when wanted)
        ++stats_.decoded;
        inserted.emplace_back(l.job.node, *slot);
        if (l.constant) {
            m.atlas->fill(*slot, to_code(l.value, range));
            m.slot_min[*slot] = m.slot_max[*slot] = m.own_min[*slot] = m.own_max[*slot] = to_code(l.value, range);
        } else if (l.payload) {
            try {
                m.gpu->add(l.job.node, *l.payload, l.job.rank, *slot);
            } catch (...) {
                cache.clear();  // the slot holds nothing: forget everything rather than show garbage
                throw;
            }
            if (m.gpu->pending() >= std::max<std::size_t>(1, m.options.batch) || m.gpu->scratch_bytes() > (std::size_t{96} << 20)) flush();
        } else {
            Stopwatch up;
            m.atlas->write(*slot, l.voxels.data());
            upload_ms += up.seconds() * 1e3;
            stats_.uploaded_bytes += 2 * l.voxels.size();
            m.slot_min[*slot] = m.own_min[*slot] = l.min, m.slot_max[*slot] = m.own_max[*slot] = l.max;
            gpu_ms += l.decode_ms;  // the CPU path's decode, on the worker
        }
        return true;
    };
    const auto all_resident = [&] {
        for (const std::uint64_t k : keys)
            if (!cache.find(k)) return false;
        return true;
    };
    std::size_t budget = converge ? ~std::size_t{0} : m.options.bricks_per_frame;
    const std::uint64_t root_key = key_of(LodChoice{octree.brick(root_node), reader.header().rank});
    for (;;) {
        {
            std::lock_guard lock(m.mutex);
            for (Loaded& l : m.done) m.ready.push_back(std::move(l));
            m.done.clear();
        }
        bool dropped = false;
        while (!m.ready.empty() && (budget > 0 || !cache.find_node(root_node))) {
            Loaded l = std::move(m.ready.front());
            m.ready.pop_front();
            dropped |= !insert(l);
            if (budget > 0) --budget;
        }
        if (converge ? all_resident() || dropped : cache.find_node(root_node) || dropped || !m.requested.count(root_key)) break;
        // Wait for the loader (what it still has for this frame is queued or loading).
        Stopwatch wait;
        std::unique_lock lock(m.mutex);
        m.arrived.wait_for(lock, std::chrono::milliseconds(50), [&] { return !m.done.empty(); });
        stats_.wait_ms += wait.seconds() * 1e3;
    }
    flush();
    if (!inserted.empty()) {
        Stopwatch up;
        glMemoryBarrier(GL_ALL_BARRIER_BITS);  // the reconstruction's image stores before the copies
        for (const auto& [node, slot] : inserted) stitch_aprons(*m.atlas, octree, node, slot, m.slot_min, m.slot_max, m.own_min, m.own_max);
        upload_ms += up.seconds() * 1e3;
    }
    stats_.decode_ms = gpu_ms, stats_.upload_ms = upload_ms;

    // 4. The page table and occupancy: each chosen brick's cells point at it, or at its nearest
    // resident stand-in (another rank of it, else an ancestor).
    watch.restart();
    const auto& grid = octree.grid(0);
    const std::size_t cells = std::size_t(grid[0]) * grid[1] * grid[2];
    std::vector<float> page(3 * 4 * cells, 0.f);  // the three planes
    std::vector<float> lo(cells, 1.f), hi(cells, 0.f);
    std::unordered_set<std::uint32_t> used_slots;
    const std::size_t size = octree.brick_size(), inner = octree.inner(), border = octree.border();
    for (std::size_t i = 0; i < selection_.size(); ++i) {
        const BrickId& b = selection_[i].brick;
        std::optional<std::uint32_t> slot = cache.find(keys[i]);
        BrickId holder = b;
        if (!slot) {
            ++stats_.missing;
            for (;;) {
                if ((slot = cache.find_node(octree.node_id(holder)))) break;
                if (holder.level + 1 >= octree.level_count()) break;
                holder = octree.parent(holder);
            }
        }
        if (!slot) continue;
        cache.touch(*slot);
        used_slots.insert(*slot);
        const auto p = m.atlas->slot_position(*slot);
        const std::uint32_t scale = 1u << b.level;
        for (std::uint32_t z = b.position[2] * scale; z < std::min(grid[2], (b.position[2] + 1) * scale); ++z)
            for (std::uint32_t y = b.position[1] * scale; y < std::min(grid[1], (b.position[1] + 1) * scale); ++y)
                for (std::uint32_t x = b.position[0] * scale; x < std::min(grid[0], (b.position[0] + 1) * scale); ++x) {
                    const std::size_t c = x + std::size_t(grid[0]) * (y + std::size_t(grid[1]) * z);
                    // The cell's brick (level of holder) in slot p: atlas = u 2^-level + slot start - stored origin.
                    const float scale = 1.f / float(1u << holder.level);
                    for (std::size_t n = 0; n < 3; ++n) {
                        const float slot_lo = float(p[n] * size);
                        const float offset = slot_lo - float(std::int64_t(holder.position[n]) * std::int64_t(inner) - std::int64_t(border));
                        page[4 * c + n] = offset;
                        page[4 * (cells + c) + n] = std::max(slot_lo + 0.5f, 0.5f + offset);
                        page[4 * (2 * cells + c) + n] = std::min(slot_lo + float(size) - 0.5f, float(octree.level_dims(holder.level)[n]) - 0.5f + offset);
                    }
                    page[4 * c + 3] = scale;
                    lo[c] = float(m.slot_min[*slot]) / 65535.f, hi[c] = float(m.slot_max[*slot]) / 65535.f;
                }
    }
    const std::vector<std::uint8_t> occupied = detail::RaycastPass::occupancy(settings, lo, hi);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage3D(m.page, 0, 0, 0, 0, GLsizei(grid[0]), GLsizei(grid[1]), GLsizei(3 * grid[2]), GL_RGBA, GL_FLOAT, page.data());
    glTextureSubImage3D(m.occupancy, 0, 0, 0, 0, GLsizei(grid[0]), GLsizei(grid[1]), GLsizei(grid[2]), GL_RED_INTEGER, GL_UNSIGNED_BYTE,
                        occupied.data());
    stats_.select_ms += watch.seconds() * 1e3;
    stats_.rendered = used_slots.size();
    stats_.converged = stats_.missing == 0;
    stats_.cache_used = cache.used(), stats_.cache_slots = cache.size(), stats_.cache_bytes = m.atlas->bytes();

    // 5. Ray casting through the page table.
    const GLuint program = m.pass->program();
    glUseProgram(program);
    const auto loc = [&](const char* name) { return glGetUniformLocation(program, name); };
    glUniform3i(loc("grid"), GLint(grid[0]), GLint(grid[1]), GLint(grid[2]));
    glUniform1i(loc("inner"), GLint(octree.inner()));
    const auto& per_axis = m.atlas->slots_per_axis();
    glUniform3f(loc("inverse_atlas"), 1.f / float(per_axis[0] * size), 1.f / float(per_axis[1] * size), 1.f / float(per_axis[2] * size));
    glBindTextureUnit(0, m.atlas->texture());
    glBindTextureUnit(2, m.occupancy);
    glBindTextureUnit(3, m.page);
    const RayFrame frame = ray_frame(settings, octree.dims(), reader.header().spacing);
    return m.pass->dispatch(frame, settings, octree.dims(), octree.inner(), &stats_.render_ms);
}

}  // namespace tamr
