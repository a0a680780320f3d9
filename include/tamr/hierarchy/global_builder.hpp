#pragma once
// Multiresolution model 2, global TA bases with per-brick cores (Sec. 4.3-4.4, 6.3, 7.3;
// Alg. 9-11; Suter et al. 2013). Three steps:
//  1. global_hooi: the whole volume's factor matrices, out of core (iterations passes);
//  2. GlobalBases: mipmapped per level, re-orthonormalized per brick row block (Alg. 9);
//  3. one more streaming pass (Alg. 11): the source is read in z-slices, every level is averaged
//     on the fly (2x2x2, odd edges alone), and each brick's region with its borders is projected
//     on its row blocks (Alg. 10) into a core, quantized (8-bit log with the hot corner by
//     default). Constant (empty) bricks are kept as their value.
// In the same pass every brick gets its LOD errors (Sec. 6.3, 7.3.3): the RMSE against the
// original over its inner region at full resolution, of its rank-K reconstruction for every K
// of the list, coarser levels trilinearly interpolated. They are computed without
// reconstructing anything at full resolution: interpolation is linear and separable, so the
// interpolated reconstruction is itself a Tucker model with factors Q_n = Up_n P_n, and
//   ||A - B_K x Q||^2 = ||A||^2 - 2 <A x Q^T, B_K> + <B_K, B_K x (Q^T Q)>,
// where A x Q^T is an R^3 sum over slabs (docs/decisions.md, "LOD errors"). Memory depends on
// X * Y and the brick size, not on Z.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <array>
#include <vector>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/hierarchy/lod_geometry.hpp"
#include "tamr/hierarchy/global_hooi.hpp"

namespace tamr {

/// The rate–distortion mode's default inner brick edge for model 2 (`tamr compress --model global`
/// with a target or --step and no --brick; the fixed-rank mode keeps the thesis's 64), and the
/// other edges a target search tries at its first step (docs/decisions.md, "Model-2 coded bricks
/// of 24³").
inline constexpr std::size_t kCodedGlobalEdge = 24;
inline constexpr std::array<std::size_t, 2> kCodedGlobalProbeEdges = {64, 32};

/// The thesis's LOD rank list (Sec. 6.3).
inline const std::vector<std::uint32_t> kDefaultLodRanks{8, 10, 12, 16, 24, 32};

/// That list for a stored rank: its ranks up to `rank`, then `rank` itself if it is not there
/// (at most kMaxLodRanks entries).
std::vector<std::uint32_t> default_lod_ranks(std::size_t rank);

struct GlobalBuildOptions {
    std::size_t inner = 64;   ///< B, inner voxels per brick axis
    std::size_t border = 6;   ///< W / 2: 2 voxels for gradients + 4 of context (Sec. 7.3.1)
    std::size_t rank = 32;    ///< R of the global bases and of every core
    QuantizationScheme quantization = default_quantization_scheme();  ///< its core part is used
    PayloadOptions payload;
    GlobalHooiOptions hooi;
    GlobalBasesOptions bases;
    /// Rate–distortion mode when step.step > 0 (as BrickedBuildOptions::step): every core is
    /// quantized at this one step (level L: step · level_step_growth^L, or coarse_step_cap's), its ranks per mode
    /// follow, and it is entropy coded; `quantization` and `payload` are then unused.
    StepQuantization step;
    double level_step_growth = 2;
    /// Rate–distortion mode, > 0: levels 1 and coarser (their cores and bases) at min(step,
    /// this) · growth^L (as BrickedBuildOptions::coarse_step_cap). 0: step.
    double coarse_step_cap = 0;
    /// Rate–distortion mode, >= 0: the error bound of BrickedBuildOptions::max_error, by a
    /// residual on each coded level-0 brick. < 0: none.
    double max_error = -1;
    /// With max_error: BrickedBuildOptions::finer_lambda.
    double finer_lambda = NAN;
    /// Ranks whose LOD error every brick records, ascending, each in [1, rank], at most 8.
    std::vector<std::uint32_t> lod_ranks = kDefaultLodRanks;
    /// Called as bricks complete with (bricks done, bricks total, source bytes read); in a
    /// distributed build, of this rank's bricks.
    std::function<void(std::uint64_t, std::uint64_t, std::uint64_t)> progress;
    /// A distributed build when set (issue 18, docs/cluster.md; collective: every rank calls
    /// build_global with the same options, its own source and sink). Each rank reads only the
    /// z-slab of its level-0 rows (plus the borders), the global HOOI sums its products in rank
    /// order and rank 0 computes the bases; the levels are then built one after the other, each
    /// rank a contiguous range of every level's rows, the slices a level hands the next in
    /// temporary files (TMPDIR) and exchanged across range boundaries; the LOD sums of coarse
    /// bricks are summed, in rank order, by the rank that builds the brick. The same group size
    /// gives the same bytes; other sizes differ by the summation order only (docs/decisions.md,
    /// "Distributed model 2"). A group of one is built as by one process (streamed), byte for
    /// byte. Memory per rank: about (inner + 2 border + 16) slices of each level's whole plane,
    /// and the LOD sums of every coarse brick its slab reaches, held until level 0 ends; or, with
    /// `memory` below that, tiled (see there).
    Communicator* communicator = nullptr;
    /// Bytes the slice windows and LOD sums may take (issue 18), 0 for no bound. A volume whose
    /// whole-plane windows exceed it is built in tiles (also by each rank of a distributed
    /// build: its rows of the finer levels): the global HOOI
    /// reads the plane in tiles of brick columns, and the bricks of the finer levels are built
    /// in boxes of tile x tile columns by tile rows, the coarse levels from a temporary file of
    /// their slices (TMPDIR); memory O(tile area x brick size) whatever X and Y. The result
    /// equals the untiled build's within the summation order of the HOOI's sums
    /// (docs/decisions.md, "Tiled model-2 builds"); the sink receives bricks in tile order (a
    /// DistributedContainerWriter lays them out as the untiled build).
    std::size_t memory = 0;
    /// Where set, the global HOOI's result is taken from it where a build of the same source
    /// with the same ranks and HOOI options made it, else computed and kept there (a target's
    /// search; GlobalHooiCache). The bytes are those of a build without it.
    GlobalHooiCache* hooi_cache = nullptr;
};

/// What an untiled model-2 build's windows and LOD sums over a width x height plane of a
/// `dims` volume take, in bytes (estimate; the global HOOI's needs if they are more).
std::size_t global_window_bytes(const Dims3& dims, std::size_t width, std::size_t height, const GlobalBuildOptions& options);

/// What a build in tiles of `tile` level-0 brick columns takes (estimate): a unit's windows
/// (its coarsest level's borders included) and the whole planes of the levels built above.
std::size_t global_tiled_bytes(const Octree& octree, const GlobalBuildOptions& options, std::size_t tile);

/// The tile edge in level-0 brick columns a model-2 build of `octree` with `options` uses: 0
/// when it is not tiled, else the largest whose global_tiled_bytes fit the budget (or, if none
/// does, the one that needs least). The levels below K = 1 + (the power of two in the tile,
/// log2) are built in tiles, the others whole.
std::size_t global_tile_bricks(const Octree& octree, const GlobalBuildOptions& options);

/// The rank the global bases of a `dims` volume have when R = `rank` is asked for: the largest
/// per-mode rank, each at most its dim and the product of the other two (the header records it).
std::size_t global_bases_rank(const Dims3& dims, std::size_t rank);

/// Builds model 2 of `source` into `sink` (bases first, then every brick). report.fits holds
/// the global HOOI fit per pass and, last, the fit of the final bases. Throws InvalidArgument on
/// bad options; whatever the source or sink throw.
BuildReport build_global(VolumeSource& source, BrickSink& sink, const GlobalBuildOptions& options = {});

/// The order in which the single-process build completes its rows (level 0 in chunks of at
/// most 16 slices, every coarser slice averaged as soon as its pair is in, a row as soon as its
/// slices with their borders are): the payload order of a model-2 container, which a
/// distributed writer reproduces. Within a row, bricks follow (y, x).
std::vector<RowId> global_row_order(const Octree& octree);

/// The LOD-error geometry of one brick along one mode: rows `fine` of the full-resolution
/// volume (the brick's inner region there) and the interpolation from its block rows, Q = Up P
/// (fine rows x block columns). Exposed for the tests.
Tensor<double> lod_interpolation(const Octree& octree, const GlobalBases& bases, std::size_t level, std::size_t mode,
                                 std::size_t index);

}  // namespace tamr
