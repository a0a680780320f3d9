#pragma once
// Reconstruction on the GPU straight from the quantized coefficients (Sec. 7.4, Alg. 12-14):
// a batch of bricks goes up as their payload bodies (quantized codes as stored, the core's
// code-to-value table beside them), and three compute passes form the n-mode products
// B x1 U1 x2 U2 x3 U3 at the chosen rank, dequantizing as they read, the last one writing the
// normalized voxels into the atlas slots and each brick's value range (for empty-space
// skipping). Model 2's global bases go up once, as floats. The CPU decoder
// (decode/brick_decoder.hpp) is the reference the tests hold it to.
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/render/brick_atlas.hpp"
#include "tamr/store/container.hpp"

namespace tamr {

class GpuReconstructor {
public:
    /// Compiles the shaders and, for a model-2 container, uploads its bases. Needs a current
    /// GL 4.5 context. Throws Error with the compiler's log.
    explicit GpuReconstructor(const ContainerReader& reader);
    ~GpuReconstructor();
    GpuReconstructor(const GpuReconstructor&) = delete;
    GpuReconstructor& operator=(const GpuReconstructor&) = delete;

    /// Queues brick `node` (non-constant) at rank k (0 or above the stored rank: the stored) for
    /// atlas slot `slot`. Throws FormatError when the payload does not fit the brick. The payload is copied: it need not outlive the call.
    void add(std::uint64_t node, const BrickPayload& payload, std::size_t k, std::uint32_t slot);
    std::size_t pending() const { return items_.size() / kItemWords; }
    /// Bytes the queued bricks send to the GPU (codes, tables, the item records).
    std::size_t pending_bytes() const { return 4 * (words_.size() + items_.size()); }
    /// GPU memory the queued bricks' intermediate products take (flush before it grows large).
    std::size_t scratch_bytes() const { return 4 * scratch_floats_; }

    struct Result {
        std::uint32_t slot;
        std::uint16_t min, max;  ///< the normalized value range written (16-bit codes)
    };
    /// Uploads and reconstructs the queued bricks into the atlas; returns their slots and value
    /// ranges in queue order. upload_ms and gpu_ms: the buffer upload, and the three passes
    /// to completion (glFinish).
    std::vector<Result> run(BrickAtlas& atlas, double* upload_ms = nullptr, double* gpu_ms = nullptr);

    /// Useful flops of one brick (as BrickDecoder::flops).
    static double flops(std::size_t size, std::size_t k);

private:
    static constexpr std::size_t kItemWords = 32;
    const ContainerReader& reader_;
    unsigned programs_[3] = {0, 0, 0};
    unsigned coeffs_ = 0, items_buffer_ = 0, bases_ = 0, scratch_ = 0, ranges_ = 0;
    std::size_t coeffs_capacity_ = 0, items_capacity_ = 0, scratch_capacity_ = 0, ranges_capacity_ = 0;
    std::vector<std::uint32_t> words_;  // codes and tables of the queued bricks
    std::vector<std::uint32_t> items_;  // kItemWords per brick
    std::vector<std::uint32_t> slots_;
    std::size_t scratch_floats_ = 0;    // the queued bricks' intermediate products
    std::size_t max_count_[3] = {0, 0, 0};
    // Model 2: where each (level, mode, index) decode factor starts in the bases buffer.
    std::vector<std::array<std::vector<std::uint32_t>, 3>> base_offsets_;
};

}  // namespace tamr
