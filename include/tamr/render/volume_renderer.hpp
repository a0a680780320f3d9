#pragma once
// The out-of-core multiresolution ray caster (Sec. 6.3, 7.4-7.5; Alg. 12-15). Each frame:
//  1. selection: the bricks the view wants (select_lod: frustum and clip culling, screen size,
//     the feature scale with the stored LOD errors, or a fixed rank), coarse ones first;
//  2. loading on a worker thread: payloads read, checked and parsed (and, on the CPU path,
//     decoded to 16 bits) without the frame waiting for them;
//  3. within a per-frame budget, finished bricks enter the GPU brick cache (brick_atlas.hpp):
//     reconstructed on the GPU from their quantized coefficients (gpu_reconstruct.hpp), or
//     written as decoded on the CPU (the comparison path, and on the GPU path every brick whose
//     residual applies: the error-bounded mode's voxel-by-voxel codes are decoded on the CPU);
//  4. the page table maps every cell of the finest brick grid to the atlas slot and level of
//     the brick that covers it — the wanted one when resident, else its nearest resident
//     ancestor, so the image refines as bricks stream in;
//  5. ray casting (the loop of gl_raycaster.hpp) samples through the page table; each sample
//     is interpolated inside one brick at its level exactly as the LOD errors define it (a
//     fine voxel x sits at level coordinate (x + 1/2) / 2^L - 1/2), the borders carrying the
//     neighbours, so no seam appears across bricks or levels; cells whose brick the transfer
//     function makes transparent are skipped.
// A converged frame (offscreen renders) waits until every wanted brick is resident.
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "tamr/render/gl_context.hpp"
#include "tamr/render/lod_selection.hpp"
#include "tamr/render/render_types.hpp"
#include "tamr/store/container.hpp"

namespace tamr {

enum class UploadPath {
    automatic,  ///< gpu, except on software GL (llvmpipe), whose "GPU" is the CPU: there cpu is faster
    gpu,        ///< quantized coefficients to the GPU, reconstructed there
    cpu,        ///< decoded on the CPU (BLAS) to 16 bits, voxels uploaded
};

struct VolumeRendererOptions {
    std::size_t gpu_budget_bytes = std::size_t{1} << 30;  ///< the brick atlas (2 bytes a voxel)
    UploadPath upload = UploadPath::automatic;
    /// Bricks entering the cache per interactive frame (decode and upload budget); a converged
    /// frame takes all.
    std::size_t bricks_per_frame = 64;
    /// Bricks reconstructed per GPU dispatch (fewer when their intermediate products would pass
    /// 96 MiB: GL guarantees storage blocks of 128 MiB).
    std::size_t batch = 64;
};

/// Per-frame statistics (Figs. 7.15/7.17).
struct FrameStats {
    double select_ms = 0;  ///< LOD selection, page table, occupancy
    double decode_ms = 0;  ///< reconstruction: GPU passes (gpu), or the worker's CPU decode (cpu)
    double upload_ms = 0;  ///< coefficient buffers (gpu) or voxels (cpu) to the GPU
    double render_ms = 0;  ///< the ray casting dispatch
    double wait_ms = 0;    ///< a converged frame's waiting for the loader
    std::size_t wanted = 0;     ///< bricks the selection chose
    std::size_t rendered = 0;   ///< bricks the page table points at (wanted or stand-ins)
    std::size_t missing = 0;    ///< wanted bricks not resident in this frame
    std::size_t decoded = 0;    ///< bricks reconstructed for this frame
    std::size_t uploaded_bytes = 0;
    std::size_t cache_used = 0, cache_slots = 0;  ///< atlas slots holding a brick / all
    std::size_t cache_bytes = 0;                  ///< the atlas's GPU memory
    bool converged = false;  ///< every wanted brick was resident
};

class VolumeRenderer {
public:
    /// Needs `context` current on the calling thread, which must make every later call. Throws
    /// InvalidArgument when the budget does not hold one brick, Error when GL refuses.
    VolumeRenderer(GlContext& context, std::shared_ptr<const ContainerReader> reader, const VolumeRendererOptions& options = {});
    ~VolumeRenderer();
    VolumeRenderer(const VolumeRenderer&) = delete;
    VolumeRenderer& operator=(const VolumeRenderer&) = delete;

    /// One frame. `lod` chooses the bricks (its max_bricks is capped at the atlas's slots);
    /// `converge` waits for every wanted brick. Throws what selection or loading throws (a
    /// corrupt payload: FormatError).
    Image render(const RenderSettings& settings, const LodOptions& lod, bool converge = true);
    /// The same frame left on the GPU: the RGBA8 texture holding it (rows from the top), valid
    /// until the next frame (a window draws it without a read-back).
    unsigned render_to_texture(const RenderSettings& settings, const LodOptions& lod, bool converge = true);
    const FrameStats& stats() const { return stats_; }
    /// The bricks the last frame wanted.
    const std::vector<LodChoice>& selection() const { return selection_; }
    /// Whether every brick the last frame wanted was resident (nothing more to refine).
    bool converged() const { return stats_.converged; }
    std::size_t slots() const;
    /// The upload path in use (automatic resolved).
    UploadPath upload_path() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    FrameStats stats_;
    std::vector<LodChoice> selection_;
};

}  // namespace tamr
