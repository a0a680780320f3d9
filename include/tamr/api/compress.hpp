#pragma once
// The stable facade for writing (docs/api.md): a volume — any input path tamr reads, or a
// caller's array — into a .tamr container, with the options of `tamr compress`. The CLI's
// compress command and the Python module call this.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tamr/codec/step_search.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/array_source.hpp"
#include "tamr/volume/open_volume.hpp"

namespace tamr {

/// One step of a long build, for a progress display: `done` of `total` `unit` in `phase`
/// ("global HOOI" slices, "compressing" bricks, "trial 2 (step 0.5)" bricks). A new phase
/// starts at done 0 or above; the last call of a phase has done == total.
struct CompressProgress {
    std::string phase, unit;
    std::uint64_t done = 0, total = 0;
};

/// `tamr compress`'s options (its --help says more); 0 and NaN mean "the default".
struct CompressOptions {
    ModelType model = ModelType::bricked;
    std::size_t brick = 0;  ///< bricked: stored edge (default 32; coded: kCodedBrickEdge = 44, or one of kCodedProbeEdges = 64, 32 where a target's brick probe prefers it, or the error-bounded mode's probe makes its smallest file there); global: inner edge (default 64; coded: kCodedGlobalEdge = 24, or one of kCodedGlobalProbeEdges = 64, 32 as the probe prefers)
    std::size_t rank = 0;   ///< per mode (default 16 bricked, 32 global)
    std::size_t border = 0; ///< global: neighbour overlap; 0 = 6 (2 in the rate–distortion mode)
    bool border_given = false;  ///< border is the caller's, even 0
    std::vector<std::uint32_t> lod_ranks;  ///< global: default 8,10,12,16,24,32 up to the rank
    bool weighted_blocks = true;           ///< global: row blocks ordered by the mode energies (else Alg. 9 plain)
    std::string quant;  ///< e.g. "U:16lin B:8log+" (default U:16lin B:8logs+)
    bool zstd = false;
    std::size_t threads = 0;     ///< 0: all cores (the process's pool and BLAS)
    std::size_t iterations = 0;  ///< bricked: HOOI sweeps (1); global: passes (2)
    std::uint64_t seed = 1;      ///< global: random HOOI start
    bool hosvd_init = false;     ///< global: HOSVD start instead of random
    // Rate–distortion mode: at most one of these four.
    double psnr = NAN, rmse = NAN, bits_per_voxel = NAN, step = NAN;
    /// (A target on an integer volume also tries the error-bounded mode below where it may pay
    /// and keeps its file where it holds more in the bits, or is smaller within the error;
    /// CompressReport::max_error says so. try_error_bounded = false builds plain files only:
    /// every level-0 brick then keeps its Tucker part, which rank truncation and the GPU's
    /// reconstruction reach.)
    bool try_error_bounded = true;
    /// Error-bounded mode (both models): every level-0 voxel decodes within this many sample units
    /// of the source (integer types: taken whole, rounded down, 0 lossless; f32: > 0), by a residual on
    /// each brick (brick_residual.hpp). With `step` the Tucker part is coded at that step, else
    /// the step that makes the smallest file is searched for. Not with psnr, rmse or bits_per_voxel.
    double max_error = NAN;
    double factor_scale = 1, deadzone = kCodedDeadzone, level_growth = 2;
    double rdo = kCodedRdo;  ///< rate–distortion optimized core codes: weight of the bits (0: rounding only)
    std::size_t max_trials = 8;
    /// A target's search on a sample first (docs/decisions.md, "Trials on a sample of the
    /// slabs"): its brick probe, step search and error-bounded family are built on 1 in this many
    /// of the volume's 64-slice slabs (kTrialSampleSlab), the whole volume then from the step and
    /// bound they point to.
    /// 0: chosen from the volume (auto_trial_sample), 1: none, every trial whole.
    std::size_t trial_sample = 0;
    /// Model 1: bytes of slice windows per process, 0 for no bound; a volume whose planes need
    /// more is built in tiles (BrickedBuildOptions::memory), the same container.
    std::size_t memory = 0;

    bool coded() const {
        return !std::isnan(psnr) || !std::isnan(rmse) || !std::isnan(bits_per_voxel) || !std::isnan(step) || !std::isnan(max_error);
    }

    std::function<void(const CompressProgress&)> progress;  ///< may be empty
    std::function<void(const std::string&)> message;        ///< trial results, warnings; may be empty
    /// A distributed build (docs/cluster.md) when set: every rank of the group calls compress
    /// with the same arguments, and together they write one container: for model 1 byte for
    /// byte the one a single process writes; for model 2 the same bytes for a given group size,
    /// within round-off of one process for another (docs/decisions.md, "Distributed model 2").
    /// Progress then counts this rank's bricks; give callbacks on one rank.
    Communicator* communicator = nullptr;
};

struct CompressReport {
    ContainerHeader header;  ///< as written (range filled in)
    BuildReport build;       ///< of the kept build
    std::vector<StepTrial> trials;  ///< rate–distortion mode: every build tried, in order
    std::string target;             ///< rate–distortion mode: the target met ("psnr 45 dB"), empty for a step
    std::size_t kept = 0;           ///< the trial written to the output
    bool target_met = true;         ///< false: the closest trial within the window was kept
    double seconds = 0;             ///< the kept build's wall time
    double total_seconds = 0;       ///< every trial included (and the brick probe)
    /// A target and no brick edge given: the brick probe's other builds at trial 1's step, one per
    /// edge not chosen (model 1: of kCodedBrickEdge and kCodedProbeEdges; model 2: of
    /// kCodedGlobalEdge and kCodedGlobalProbeEdges); empty without.
    struct BrickProbe {
        std::size_t edge = 0;
        double psnr = NAN, bits_per_voxel = 0;
    };
    std::vector<BrickProbe> probes;
    /// Trials on a sample of the slabs (CompressOptions::trial_sample): 1 in `sample_stride`
    /// slabs; every build on it, its brick probe's included, in order (their bits/voxel those of
    /// the sample's file). Empty where the search built the whole volume only.
    std::size_t sample_stride = 1;
    std::vector<StepTrial> sample_trials;
    std::uint64_t file_bytes = 0;
    double level0_rmse = NAN, level0_psnr = NAN;  ///< rate–distortion mode, as extracted at full rank
    /// The kept file's error bound: max_error's, or the one a bits/voxel target chose where the
    /// error-bounded family held more in its bits (integer volumes); NaN for a plain file.
    double max_error = NAN;
};

/// The slab thickness of a trial sample (CompressOptions::trial_sample).
inline constexpr std::size_t kTrialSampleSlab = 64;
/// trial_sample = 0's choice for a volume of `dims`: 1 (no sample) below 2^26 voxels or 8
/// slabs of kTrialSampleSlab slices; else 1 in (slabs / 2) slabs, at most 1 in 8, so that the
/// sample holds at least 2 slabs.
std::size_t auto_trial_sample(const Dims3& dims);

/// Opens the source afresh (a rate–distortion search builds several times).
using SourceFactory = std::function<std::unique_ptr<VolumeSource>()>;

/// Compresses what `open` gives into `output` (written under a temporary name, renamed when
/// complete: an old file of that name stays until then). Throws InvalidArgument for options
/// that contradict each other or a target not reached, and whatever reading or writing throws.
CompressReport compress(const SourceFactory& open, const std::filesystem::path& output, const CompressOptions& options);
/// From any input tamr reads (open_volume's names and options).
CompressReport compress(const std::string& input, const std::filesystem::path& output, const CompressOptions& options,
                        const OpenOptions& open = {});
/// From a caller's memory, read in place.
CompressReport compress(const ArrayView& array, const std::filesystem::path& output, const CompressOptions& options);

}  // namespace tamr
