#pragma once
// Multiresolution model 1, the bricked TA octree (Sec. 4.2; Suter et al. 2011): every brick of
// every level is its own rank-R Tucker model (HOOI), quantized into a payload. Leaves sample the
// source; each parent is built from its eight children, reconstructed (from their quantized
// payloads) and averaged, so a parent costs no extra pass over the source. The source is read
// once in z-slabs; memory depends on X*Y and the brick size, not on Z — or, with a memory
// budget, on the tile area only (tiles of brick columns, level by level); and the rows of
// every level can be split over the ranks of an MPI job (docs/cluster.md).

#include <array>
#include <cmath>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <vector>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/hierarchy/brick_sink.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/volume/volume_source.hpp"

namespace tamr {

class Communicator;

/// The rate–distortion mode's default stored brick edge (`tamr compress --bpv` etc. without
/// --brick): 40 inner + 2 × 2 border. Chosen by PSNR at equal bits on the three CT/MRI volumes
/// of ../shared/data once borders were no longer decomposed (docs/decisions.md, "Coded borders").
inline constexpr std::size_t kCodedBrickEdge = 44;
/// The other edges a model-1 target search (`--psnr`, `--rmse`, `--bpv` without --brick) tries at
/// its first step: smooth volumes prefer larger bricks, a CT whose body fills a small part of its
/// field of view smaller ones (docs/decisions.md, "Brick probe").
inline constexpr std::array<std::size_t, 2> kCodedProbeEdges = {64, 32};

struct BrickedBuildOptions {
    std::size_t inner = 28;   ///< inner voxels per brick axis
    std::size_t border = 2;   ///< overlap on each side: 28 + 2 + 2 = 32
    std::size_t rank = 16;    ///< rank per mode (at most the brick size)
    QuantizationScheme quantization = default_quantization_scheme();
    PayloadOptions payload;
    std::size_t hooi_iterations = 1;  ///< ALS sweeps after the HOSVD init (docs/decisions.md, "Model 1 HOOI")
    /// Rate–distortion mode when > 0 (beyond the thesis): every brick is a full-rank HOSVD whose
    /// coefficients are quantized at this one core step (the volume's units, StepQuantization)
    /// and entropy coded; ranks follow per brick and mode, bricks whose variance is below
    /// step²/12 become constant. `rank`, `quantization` and `payload` are then unused.
    StepQuantization step;
    /// Rate–distortion mode: level L is quantized at step · growth^L. Coarser levels only
    /// stand in for level 0 at a distance (their error against the source is mostly the
    /// averaging), so a coarser step there buys level 0 bytes (docs/decisions.md, "Coarse levels").
    double level_step_growth = 2;
    /// Rate–distortion mode, > 0: levels 1 and coarser are quantized at min(step, this) ·
    /// growth^L. The error-bounded mode's smallest file may lie at a step so coarse that level
    /// 0's Tucker part is nothing and its residual codes the volume; the coarser levels, which
    /// have no residual, keep a step that still shows them (docs/decisions.md, "Residuals for a
    /// point-wise error bound"). 0: step.
    double coarse_step_cap = 0;
    /// Rate–distortion mode, >= 0: every level-0 voxel decodes (at full rank) within this many
    /// sample units of the source; each coded brick of level 0 carries a residual
    /// (brick_residual.hpp), and a brick is constant only where its mean holds the bound. For
    /// integer sample types the bound is whole (0: lossless). < 0: no bound.
    double max_error = -1;
    /// With max_error: each level-0 brick of an integer type keeps the bound or one less,
    /// whichever costs less in squared error + this · bits (code_residual's finer_lambda; a
    /// target's mixed bounds). NaN: max_error everywhere; +inf: max_error everywhere, the trades
    /// reported (finer_trades) as a finite slope reports them; a negative slope is refused.
    double finer_lambda = NAN;
    /// Called as bricks complete with (bricks done, bricks total, source bytes read); in a
    /// distributed build, of this rank's bricks.
    std::function<void(std::uint64_t, std::uint64_t, std::uint64_t)> progress;
    /// A distributed build when set (issue 18, docs/cluster.md): collective, every rank of the
    /// group calls build_bricked with the same options and its own source and sink; this rank
    /// builds a contiguous range of rows of every level, and its sink sees only those bricks.
    /// The bricks equal the single-process build's bit for bit, whatever the group's size.
    Communicator* communicator = nullptr;
    /// Bytes the slice windows may take (issue 18), 0 for no bound. A volume whose whole-plane
    /// windows exceed it is built in square tiles of brick columns, level by level, its
    /// levels handed on through temporary files (TMPDIR): memory O(tile area x brick size),
    /// whatever X and Y. The bricks are the untiled build's bit for bit; the sink receives
    /// them in tile order (a DistributedContainerWriter lays them out as the untiled build).
    std::size_t memory = 0;
};

/// Throws InvalidArgument for options build_bricked would refuse for a volume of `dims` (a
/// step that is neither 0 nor finite and positive, a rank above the brick, an odd inner edge).
void check_bricked_options(const Dims3& dims, const BrickedBuildOptions& options);

/// What an untiled build's windows over a width x height plane take, in bytes (estimate).
std::size_t bricked_window_bytes(std::size_t width, std::size_t height, const BrickedBuildOptions& options);

/// The tile edge in brick columns a build of `octree` with `options` uses (its memory bound):
/// 0 when it is not tiled.
std::size_t bricked_tile_bricks(const Octree& octree, const BrickedBuildOptions& options);

/// One row of bricks (one z position) of one level.
struct RowId {
    std::uint32_t level = 0;
    std::uint32_t row = 0;
    friend bool operator==(const RowId&, const RowId&) = default;
};

/// The order in which the single-process build completes its rows (level 0 in slabs, each
/// coarser row as soon as its slices are in): the payload order of a model-1 container, which a
/// distributed writer reproduces (store/distributed_writer.hpp). Within a row, bricks follow
/// (y, x).
std::vector<RowId> bricked_row_order(const Octree& octree);

struct BuildReport {
    std::vector<std::uint64_t> bricks_per_level;
    std::vector<std::uint64_t> constant_per_level;
    std::uint64_t payload_bytes = 0;
    std::uint64_t source_voxels = 0;
    ValueRange range;
    /// Model 1: wall seconds "read" and "total"; summed over threads "decompose", "encode",
    /// "reconstruct". Model 2: wall "hooi", "bases", "read", "total"; thread seconds "cores",
    /// "encode", "lod".
    PhaseTimes times;
    /// Model 2: the global HOOI fit of the bases entering each pass, then of the final bases.
    std::vector<double> fits;
    /// Level 0 at full rank against the source, over inner voxels, after rounding to the
    /// source's sample type as `tamr extract` writes it: the sum of squared errors.
    double level0_squared_error = 0;
    /// Sum over bricks of the largest per-mode rank stored (constant bricks count 0).
    std::uint64_t rank_sum = 0;
    /// With finer_lambda (mixed bounds, or +inf): per coded level-0 brick, the squared error the bound
    /// one less saves and the bits it costs (CodedResidual::finer_saved, finer_bits), in no
    /// particular order; empty otherwise. A distributed build gathers every rank's on every
    /// rank (gather_finer_trades).
    std::vector<std::array<double, 2>> finer_trades;
};

/// Every rank's `trades` on every rank, rank 0's first, then rank 1's, and so on.
void gather_finer_trades(Communicator& comm, std::vector<std::array<double, 2>>& trades);

/// Builds every brick of the octree of `source` into `sink`, streaming the source once.
/// Throws InvalidArgument on bad options, and whatever the source or sink throw.
BuildReport build_bricked(VolumeSource& source, BrickSink& sink, const BrickedBuildOptions& options = {});

}  // namespace tamr
