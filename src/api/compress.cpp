#include "tamr/api/compress.hpp"

#include <fmt/format.h>

#include <cmath>
#include <map>
#include <tuple>
#include <optional>

#include "tamr/codec/brick_residual.hpp"
#include "tamr/codec/step_search.hpp"
#include "tamr/core/communicator.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/store/distributed_writer.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/blas_kernel.hpp"
#include "tamr/volume/slab_sample.hpp"

namespace tamr {

namespace {

// A float volume's (finite) values beyond +-kLargestSample cannot be squared and summed by
// the decompositions (one pass over the volume, cached by the source).
void refuse_huge_values(VolumeSource& source) {
    if (!dtype_is_float(source.info().dtype)) return;
    const ValueRange r = source.value_range();
    if (!(std::abs(r.min) <= kLargestSample) || !(std::abs(r.max) <= kLargestSample))
        throw InvalidArgument(source.name() + ": values from " + std::to_string(r.min) + " to " + std::to_string(r.max) +
                              " go beyond +-1e30, more than float arithmetic can square and sum; rescale the data");
}

std::unique_ptr<VolumeSource> open_source(const SourceFactory& open) {
    auto source = open();
    if (!source) throw InvalidArgument("compress: the source factory gave no source");
    return source;
}

// As open_source, and a float volume's values checked (one pass over them, unless its header
// states the range).
std::unique_ptr<VolumeSource> open_checked(const SourceFactory& open) {
    auto source = open_source(open);
    refuse_huge_values(*source);
    return source;
}

void say(const CompressOptions& o, const std::string& text) {
    if (o.message) o.message(text);
}

// Progress of one phase of bricks, as the builders report it.
std::function<void(std::uint64_t, std::uint64_t, std::uint64_t)> brick_progress(const CompressOptions& o, std::string phase) {
    if (!o.progress) return {};
    return [&o, phase = std::move(phase)](std::uint64_t done, std::uint64_t total, std::uint64_t) {
        o.progress({phase, "bricks", done, total});
    };
}

// The target of a coded build; throws InvalidArgument unless at most one is given.
std::optional<RateTarget> rate_target(const CompressOptions& o) {
    std::vector<RateTarget> given;
    if (!std::isnan(o.psnr)) given.push_back({RateTarget::Kind::psnr, o.psnr});
    if (!std::isnan(o.rmse)) given.push_back({RateTarget::Kind::rmse, o.rmse});
    if (!std::isnan(o.bits_per_voxel)) given.push_back({RateTarget::Kind::bits_per_voxel, o.bits_per_voxel});
    if (given.size() + (std::isnan(o.step) ? 0 : 1) > 1) throw InvalidArgument("give one of --psnr, --rmse, --bpv and --step");
    if (!std::isnan(o.step) && !(o.step > 0 && std::isfinite(o.step))) throw InvalidArgument("--step must be finite and > 0");
    for (const RateTarget& t : given)
        if (!std::isfinite(t.value)) throw InvalidArgument("the target " + t.to_string() + " is not finite");
    if (given.empty()) return std::nullopt;
    return given[0];
}

bool is_root(const Communicator* comm) { return !comm || comm->rank() == 0; }

// What of a --memory budget the builders' windows may take: the rest holds the writer's index of
// every brick (rank 0's in a distributed build), sizeof(BrickEntry) = 96 bytes a brick.
std::size_t window_budget(std::size_t memory, const Dims3& dims, std::size_t inner, std::size_t border) {
    if (memory == 0 || inner == 0) return memory;  // a bad edge: the options' check says so
    const std::size_t index = sizeof(BrickEntry) * Octree(dims, inner, border).total_bricks();
    return memory > index ? memory - index : 1;
}

// One build into `path` by build(sink): straight into a ContainerWriter, or, when `placed` (a
// distributed or tiled build, whose bricks arrive in another order), through a
// DistributedContainerWriter (of a group of one without MPI) that lays the payloads out in the
// single-process order row_order().
template <class RowOrder, class Build>
BuildReport build_container(const ContainerHeader& header, const std::filesystem::path& path, Communicator* comm, bool placed,
                            RowOrder&& row_order, Build&& build, std::uint64_t& file_bytes, double& finish_seconds) {
    if (!placed) {
        ContainerWriter writer(path, header);
        BuildReport r = build(writer);
        Stopwatch watch;
        writer.finish();
        finish_seconds = watch.seconds();
        file_bytes = std::filesystem::file_size(path);
        return r;
    }
    SerialCommunicator one;
    DistributedContainerWriter writer(path, header, comm ? *comm : one, row_order());
    BuildReport r = build(writer);
    Stopwatch watch;
    file_bytes = writer.finish();
    finish_seconds = watch.seconds();
    return r;
}

// One model-2 build into `path`: by this process, or this rank's part of a distributed one.
BuildReport build_model2(VolumeSource& source, const ContainerHeader& header, GlobalBuildOptions options,
                         const std::filesystem::path& path, Communicator* comm, std::uint64_t& file_bytes, double& finish_seconds) {
    options.communicator = comm;
    const bool tiled = !comm && global_tile_bricks(header.octree(), options) > 0;
    return build_container(
        header, path, comm, comm || tiled, [&] { return global_row_order(header.octree()); },
        [&](BrickSink& sink) { return build_global(source, sink, options); }, file_bytes, finish_seconds);
}

// One model-1 build into `path`: by this process (tiled or not), or this rank's part of a
// distributed one.
BuildReport build_model1(VolumeSource& source, const ContainerHeader& header, BrickedBuildOptions options,
                         const std::filesystem::path& path, Communicator* comm, std::uint64_t& file_bytes, double& finish_seconds) {
    const bool tiled = bricked_tile_bricks(header.octree(), options) > 0;
    options.communicator = comm;
    return build_container(
        header, path, comm, comm || tiled, [&] { return bricked_row_order(header.octree()); },
        [&](BrickSink& sink) { return build_bricked(source, sink, options); }, file_bytes, finish_seconds);
}

// A new temporary file next to `output` that every rank names alike (rank 0 creates it).
std::filesystem::path shared_temporary_file(const std::filesystem::path& output, Communicator* comm) {
    if (!comm) return reserve_temporary_file(output);
    std::vector<unsigned char> name;
    if (comm->rank() == 0) {
        const std::string s = reserve_temporary_file(output).string();
        name.assign(s.begin(), s.end());
    }
    comm->broadcast(name, 0);
    return std::string(name.begin(), name.end());
}

// The value range, each rank scanning its share of the slices.
ValueRange shared_value_range(const SourceFactory& open, Communicator* comm) {
    if (!comm) return open()->value_range();
    auto source = open();
    // As VolumeSource::value_range: a range the header states wins (every rank reads it alike).
    if (source->info().range) return *source->info().range;
    const std::size_t depth = source->dims()[2], ranks = std::size_t(comm->size()), me = std::size_t(comm->rank());
    const ValueRange mine = source->scan_range(depth * me / ranks, depth * (me + 1) / ranks);
    double range[2] = {mine.min, -mine.max};
    comm->min(range);
    return {range[0], -range[1]};
}

// Whether a model-2 build is tiled.
void say_global_tiles(const CompressOptions& o, const Octree& octree, const GlobalBuildOptions& options) {
    if (const std::size_t tile = global_tile_bricks(octree, options))
        say(o, fmt::format("tiles of {} x {} brick columns, to stay within {:.0f} MiB of windows (estimated {:.0f} MiB)", tile, tile,
                           double(options.memory) / (1 << 20), double(global_tiled_bytes(octree, options, tile)) / (1 << 20)));
}

// Whether a model-1 build is tiled.
void say_bricked_tiles(const CompressOptions& o, const Octree& octree, const BrickedBuildOptions& options) {
    if (const std::size_t tile = bricked_tile_bricks(octree, options))
        say(o, fmt::format("tiles of {} x {} brick columns, level by level, to stay within {:.0f} MiB of windows", tile, tile,
                           double(options.memory) / (1 << 20)));
}

CompressReport compress_global(const SourceFactory& open, const std::filesystem::path& output, const CompressOptions& o) {
    auto source = open_checked(open);
    GlobalBuildOptions options;
    options.inner = o.brick ? o.brick : 64;
    options.border = o.border_given ? o.border : 6;
    // A volume smaller than R has bases of a lower rank: build (and record) that one.
    options.rank = global_bases_rank(source->dims(), o.rank ? o.rank : 32);
    options.lod_ranks = o.lod_ranks.empty() ? default_lod_ranks(options.rank) : o.lod_ranks;
    // Model 2's bases are float32: a factor setting would be recorded but change nothing.
    if (o.quant.find("U:") != std::string::npos)
        throw InvalidArgument("--quant '" + o.quant + "': the U: part has no effect with --model global (its bases are "
                              "float32); give only the core part, e.g. --quant B:8logs+");
    if (!o.quant.empty()) options.quantization = parse_quantization_scheme(o.quant);
    options.payload.lossless = o.zstd;
    options.hooi.iterations = o.iterations ? o.iterations : 2;
    options.hooi.seed = o.seed;
    options.hooi.init = o.hosvd_init ? Init::hosvd : Init::random;
    options.bases.weighted = o.weighted_blocks;
    options.memory = window_budget(o.memory, source->dims(), options.inner, options.border);
    CompressReport r;
    r.header = container_header(source->info(), options);
    const Octree octree = r.header.octree();
    say(o, fmt::format("{} {} {} -> {}: model 2, {} levels, {} bricks of {}^3 (+{} border), rank {}, {}{}", source->name(),
                       dims_to_string(r.header.dims), dtype_name(r.header.dtype), output.string(), octree.level_count(),
                       octree.total_bricks(), options.inner, options.border, options.rank, options.quantization.name(),
                       o.communicator ? fmt::format(", {} ranks", o.communicator->size()) : std::string()));
    say_global_tiles(o, octree, options);
    const std::size_t depth = r.header.dims[2];
    const std::size_t passes = options.hooi.iterations + (options.hooi.init == Init::hosvd ? 1 : 0);
    if (o.progress) {
        options.hooi.progress = [&](std::size_t pass, std::size_t, std::size_t done, std::size_t) {
            o.progress({"global HOOI", "slices", (pass - 1) * depth + done, passes * depth});
        };
    }
    options.progress = brick_progress(o, "compressing");
    Stopwatch watch;
    double finish_seconds = 0;
    r.build = build_model2(*source, r.header, options, output, o.communicator, r.file_bytes, finish_seconds);
    r.build.times.add("finish", finish_seconds);
    r.header.range = r.build.range;
    r.seconds = r.total_seconds = watch.seconds();
    return r;
}

CompressReport compress_bricked(const SourceFactory& open, const std::filesystem::path& output, const CompressOptions& o) {
    if (!o.lod_ranks.empty()) throw InvalidArgument("--lod-ranks is for --model global");
    auto source = open_checked(open);
    BrickedBuildOptions options;
    options.border = 2;
    options.inner = (o.brick ? o.brick : 32) - 2 * options.border;
    options.rank = o.rank ? o.rank : 16;
    if (!o.quant.empty()) options.quantization = parse_quantization_scheme(o.quant);
    options.payload.lossless = o.zstd;
    options.hooi_iterations = o.iterations ? o.iterations : 1;
    options.memory = window_budget(o.memory, source->dims(), options.inner, options.border);
    check_bricked_options(source->dims(), options);  // before anything is said or written
    CompressReport r;
    r.header = container_header(source->info(), options);
    const Octree octree = r.header.octree();
    say(o, fmt::format("{} {} {} -> {}: {} levels, {} bricks of {}^3, rank {}, {}{}", source->name(), dims_to_string(r.header.dims),
                       dtype_name(r.header.dtype), output.string(), octree.level_count(), octree.total_bricks(), octree.brick_size(),
                       options.rank, options.quantization.name(),
                       o.communicator ? fmt::format(", {} ranks", o.communicator->size()) : std::string()));
    say_bricked_tiles(o, octree, options);
    options.progress = brick_progress(o, "compressing");
    Stopwatch watch;
    double finish_seconds = 0;
    r.build = build_model1(*source, r.header, options, output, o.communicator, r.file_bytes, finish_seconds);
    r.build.times.add("finish", finish_seconds);
    r.header.range = r.build.range;
    r.seconds = r.total_seconds = watch.seconds();
    return r;
}

// One coded build (rate–distortion mode) at `step` into `path`.
struct CodedBuild {
    StepTrial trial;
    BuildReport report;
    ContainerHeader header;
    double seconds = 0;
    std::uint64_t file_bytes = 0;
};

// The error-bounded mode's cap on the coarser levels' step (BrickedBuildOptions::coarse_step_cap):
// level 0 may be coded at a step where its Tucker part is nothing (the residual then codes it:
// the LIDC lossless 10% smaller so), but the coarser levels have no residual and must still show
// the volume (docs/decisions.md, "Residuals for a point-wise error bound", "Coarse levels of
// bounded files"). Integer volumes: 16 sample units (the lossless bound's 16 residual steps), or
// one residual step of a bound of 8 or more; f32: 16 residual steps. Scaled with the bound alone (16
// residual steps at every E), the LIDC's level 1 fell to constant bricks from E = 1 on (20.9 dB
// against the averaged source, 33.6 now).
constexpr double kBoundedCoarseSteps = 16, kBoundedCoarseBoundSteps = 1;

double bounded_coarse_step(double max_error, const VolumeSource& source) {
    const DType type = source.info().dtype;
    const double step = residual_step(max_error, type);
    if (dtype_is_float(type)) return kBoundedCoarseSteps * step;
    return std::max(kBoundedCoarseSteps * double(residual_step(0, type)), kBoundedCoarseBoundSteps * step);
}

// `first`: the first build of a search, which says whether it is tiled.
// `finer_lambda`: the builders' (mixed bounds), NaN for none, +inf for none with the trades.
// `hooi_cache`: model 2's global HOOI results of this source across a search's builds.
CodedBuild build_coded(const SourceFactory& open, const CompressOptions& o, double step, const std::filesystem::path& path,
                       const std::string& label, bool first, double finer_lambda = NAN, GlobalHooiCache* hooi_cache = nullptr) {
    auto source = open_checked(open);
    const bool global = o.model == ModelType::global;
    BrickedBuildOptions bricked;
    GlobalBuildOptions model2;
    if (global) {
        model2.inner = o.brick ? o.brick : kCodedGlobalEdge;
        model2.border = o.border_given ? o.border : 2;
        // The bases span every row block at full rank unless a rank asks for fewer columns (their
        // blocks then hold at most the inner rows' count: GlobalBasesOptions::inner_rows; the
        // extra global columns only shape the border rows' extension).
        const std::size_t edge = model2.inner + 2 * model2.border;
        model2.rank = global_bases_rank(source->dims(), std::min(o.rank ? o.rank : edge, edge));
        model2.lod_ranks = o.lod_ranks.empty() ? default_lod_ranks(model2.rank) : o.lod_ranks;
        model2.hooi.iterations = o.iterations ? o.iterations : 2;
        model2.hooi.seed = o.seed;
        model2.hooi.init = o.hosvd_init ? Init::hosvd : Init::random;
        model2.bases.weighted = o.weighted_blocks;
        model2.step = {step, o.factor_scale, o.deadzone, o.rdo};
        model2.level_step_growth = o.level_growth;
        if (!std::isnan(o.max_error)) model2.max_error = o.max_error, model2.coarse_step_cap = bounded_coarse_step(o.max_error, *source);
        model2.finer_lambda = finer_lambda;
        model2.hooi_cache = hooi_cache;
        model2.memory = window_budget(o.memory, source->dims(), model2.inner, model2.border);
    } else {
        bricked.border = 2;
        bricked.inner = (o.brick ? o.brick : kCodedBrickEdge) - 2 * bricked.border;
        bricked.step = {step, o.factor_scale, o.deadzone, o.rdo};
        bricked.level_step_growth = o.level_growth;
        if (!std::isnan(o.max_error)) bricked.max_error = o.max_error, bricked.coarse_step_cap = bounded_coarse_step(o.max_error, *source);
        bricked.finer_lambda = finer_lambda;
        bricked.memory = window_budget(o.memory, source->dims(), bricked.inner, bricked.border);
    }
    CodedBuild out;
    out.header = global ? container_header(source->info(), model2) : container_header(source->info(), bricked);
    if (first && global) say_global_tiles(o, out.header.octree(), model2);
    if (first && !global) say_bricked_tiles(o, out.header.octree(), bricked);
    bricked.progress = model2.progress = brick_progress(o, label);
    Stopwatch watch;
    std::uint64_t file_bytes = 0;
    double finish_seconds = 0;
    if (global)
        out.report = build_model2(*source, out.header, model2, path, o.communicator, file_bytes, finish_seconds);
    else
        out.report = build_model1(*source, out.header, bricked, path, o.communicator, file_bytes, finish_seconds);
    out.header.range = out.report.range;
    out.seconds = watch.seconds();
    const double voxels = double(out.report.source_voxels);
    // +inf: one bound everywhere (its trades reported), as NaN is.
    out.trial = {step, std::sqrt(out.report.level0_squared_error / voxels), 8.0 * double(file_bytes) / voxels, o.max_error,
                 std::isfinite(finer_lambda) ? finer_lambda : NAN};
    out.file_bytes = file_bytes;
    return out;
}

// The finest step a target's search may build on bricks of up to `edge`³ stored voxels: a core
// coefficient is at most its brick's Frobenius norm (orthonormal factors; a model-2 brick's rows
// of the global bases and their mipmaps have a spectral norm of at most 1), at most
// max |x| · edge^(3/2), and its code must stay below kMaxCoefficientCode: with a factor 2 to
// spare, step >= max |x| · edge^(3/2) / 2^29. (The LIDC's 8 bits at 64³: 2.4e-4.)
double finest_step(const ValueRange& range, std::size_t edge) {
    const double peak = std::max(std::fabs(range.min), std::fabs(range.max));
    return std::max(peak, 1e-30) * std::pow(double(edge), 1.5) / double(std::int64_t{1} << 29);
}

// A target tries the error-bounded family where the plain build's level-0 RMSE (--bpv) or the
// target's RMSE (--psnr, --rmse) is at most this many sample units, with at most
// kBoundedTrials builds for its step walk.
constexpr double kBoundedTryRmse = 3;
constexpr std::size_t kBoundedTrials = 5, kBoundedNextTrials = 3;

// What a target asks of the error-bounded family: a size (bits/voxel at most `limit`, the
// lowest error wanted) or an error (RMSE at most `limit`, the smallest file wanted); `within`
// is the search's own test of a trial (StepSearch::within).
struct BoundedGoal {
    bool size = false;
    double limit = 0;
    std::function<bool(const StepTrial&)> within;
};

// A file mixed bounds can make: at λ, its predicted bits and squared error (over the volume).
struct MixedState {
    double lambda = 0, bits = 0, squared = 0;
};

// Every file a λ can make, from the file at the coarser bound everywhere (its bits and squared
// error) and each brick's trade (squared error saved, bits spent by the finer bound;
// CodedResidual): a brick takes the finer bound where saved > λ · bits, so as λ falls a brick
// of positive saved and bits turns finer at its slope saved / bits, one of negative both turns
// back, one of bits <= 0 and saved > 0 (or bits < 0 and saved >= 0) is finer at every λ > 0, and
// the rest never. One state per gap between distinct slopes, λ its geometric middle (so no
// brick sits on its edge); sorted first, so that the sums do not depend on the bricks' order.
std::vector<MixedState> mixed_states(std::vector<std::array<double, 2>> bricks, double bits, double squared) {
    std::sort(bricks.begin(), bricks.end());
    struct Event {
        double slope, bits, squared;  // what crossing below the slope adds
    };
    std::vector<Event> events;
    for (const auto& [saved, spent] : bricks) {
        if (spent < 0 || (spent == 0 && saved > 0)) bits += spent, squared -= saved;  // finer at the largest λ
        if (spent > 0 && saved > 0) events.push_back({saved / spent, spent, -saved});
        if (spent < 0 && saved < 0) events.push_back({saved / spent, -spent, saved});
    }
    std::sort(events.begin(), events.end(), [](const Event& a, const Event& b) {
        return a.slope != b.slope ? a.slope > b.slope : a.bits != b.bits ? a.bits < b.bits : a.squared < b.squared;
    });
    std::vector<MixedState> states;
    states.push_back({events.empty() ? 1.0 : 2 * events.front().slope, bits, squared});
    for (std::size_t i = 0; i < events.size();) {
        const double slope = events[i].slope;
        for (; i < events.size() && events[i].slope == slope; ++i) bits += events[i].bits, squared += events[i].squared;
        const double next = i < events.size() ? events[i].slope : 0;
        states.push_back({next > 0 ? std::sqrt(slope * next) : slope / 2, bits, squared});
    }
    return states;
}

// The error-bounded family's builds for one target: `trial(E, step, λ, trades)` builds one and
// returns its StepTrial (λ: the builders' finer_lambda, infinite for E everywhere; `trades`: a
// build of E everywhere that reports its bricks' trades too, `last_trades()` then giving them);
// each is built once.
// A bounded file's RMSE has been 0.089-0.13 · (2E + 1) on the LIDC and the embryo, so no bound
// above ⌊(rmse / 0.08 - 1) / 2⌋ can be within `rmse` (largest_bound).
template <class Trial>
class BoundedFamily {
public:
    BoundedFamily(DType type, Trial& trial, std::function<std::vector<std::array<double, 2>>()> last_trades)
        : type_(type), trial_(trial), last_trades_(std::move(last_trades)) {}
    /// From now on builds of one bound everywhere report their bricks' trades (BuildReport::
    /// finer_trades; each brick's residual coded a second time, at the bound below: perf put the
    /// residual coding at about a fifth of a bounded build, not timed alone), so that one of them can be mixed with the
    /// bound below it without a build for the trades (mix). Off for step walks.
    void want_trades(bool on) { want_trades_ = on; }

    static double largest_bound(double rmse) { return std::max(0.0, std::floor((rmse / 0.08 - 1) / 2)); }

    const StepTrial& at(double bound, double step, double lambda = INFINITY) {
        const std::tuple key{bound, step, lambda};
        auto it = tried_.find(key);
        if (it == tried_.end()) {
            const bool trades = want_trades_ && std::isinf(lambda);
            it = tried_.emplace(key, trial_(bound, step, lambda, trades)).first;
            if (trades) trades_[{bound, step}] = last_trades_();
        }
        return it->second;
    }
    /// A build of (bound, step) made elsewhere (the brick probe's) stands for it from now on.
    void replace(double bound, double step, const StepTrial& t) { tried_[{bound, step, INFINITY}] = t; }
    /// Mixed bounds (docs/decisions.md, "Mixed bounds"): at `step`, each level-0 brick at `bound`
    /// or one less, whichever costs less in squared error + λ · bits (the builders'
    /// finer_lambda), for the goal. One build at the slope between the two bounds' files reports
    /// what the finer bound saves and costs in each brick (`last_trades()`: the last build's
    /// BuildReport::finer_trades); from them every file a λ can make is predicted (mixed_states),
    /// the best within the goal (aimed a little inside it) is built, and where the build misses
    /// the goal (the coarser levels, built from level 0, move a little) the aim is moved in by as
    /// much for a third. The bricks' slopes crowd together (the LIDC at E = 1: from 1.07 to 0.83
    /// bits/voxel between λ = 0.30 and 0.36), so a search on λ alone took many builds. Where
    /// the file at `bound` reported its trades (want_trades), they stand for that build.
    void mix(double bound, double step, double voxels, const BoundedGoal& goal) {
        const StepTrial coarse = at(bound, step), fine = at(bound - 1, step);
        const double slope = (coarse.rmse * coarse.rmse - fine.rmse * fine.rmse) / (fine.bits_per_voxel - coarse.bits_per_voxel);
        if (!(slope > 0) || !std::isfinite(slope)) return;
        std::vector<std::array<double, 2>> trades;
        if (const auto it = trades_.find({bound, step}); it != trades_.end()) {
            trades = it->second;
        } else {
            (void)at(bound, step, slope);  // a candidate itself, and the trades' report
            trades = last_trades_();
        }
        const std::vector<MixedState> states = mixed_states(std::move(trades), coarse.bits_per_voxel * voxels, coarse.rmse * coarse.rmse * voxels);
        double aim = goal.size ? 0.998 : 0.995;  // inside the goal's limit
        double tried = NAN;
        for (int attempt = 0; attempt < 2; ++attempt) {
            const MixedState* best = nullptr;
            for (const MixedState& m : states) {
                const bool inside = goal.size ? m.bits <= aim * goal.limit * voxels : m.squared <= std::pow(aim * goal.limit, 2) * voxels;
                if (!inside) continue;
                if (!best || (goal.size ? m.squared < best->squared : m.bits < best->bits)) best = &m;
            }
            if (!best || best->lambda == tried || best->lambda == slope) return;
            tried = best->lambda;
            const StepTrial& t = at(bound, step, best->lambda);
            if (goal.within(t)) return;
            const double actual = goal.size ? t.bits_per_voxel : t.rmse;
            aim *= goal.limit / actual;  // the miss, taken off the aim
        }
    }

    /// The Tucker step of the smallest file at `bound`, walked from 16 of its residual steps.
    double walk(double bound, std::size_t budget) { return walk_from(bound, 16.0 * residual_step(bound, type_), budget); }
    double walk_from(double bound, double start, std::size_t budget) {
        const bool wanted = want_trades_;
        want_trades_ = false;  // a walk's files are compared by size alone
        const double best = walk_bounded_step(start, budget, [&](double step) { return at(bound, step).bits_per_voxel; });
        want_trades_ = wanted;
        return best;
    }

private:
    DType type_;
    Trial& trial_;
    std::function<std::vector<std::array<double, 2>>()> last_trades_;
    bool want_trades_ = false;
    std::map<std::tuple<double, double, double>, StepTrial> tried_;
    std::map<std::pair<double, double>, std::vector<std::array<double, 2>>> trades_;  // by (bound, step)
};

// Where the error-bounded family's search went (try_bounded_family), for a whole volume's
// verification of a sample's (verify_bounded_family): the step its bounds were compared at, the
// bound it settled on there (NaN: none within the goal at `top`), and the neighbour bound's
// walked step where that made a better file than the bound's (a size: E - 1 within it; an
// error: E's own smaller there), else NaN.
struct FamilyPath {
    double step = NAN, bound = NAN, walked_step = NAN;
};

// The error-bounded family for a target (docs/decisions.md, "--bpv tries the error-bounded
// mode", "--psnr and --rmse try the error-bounded mode", "Mixed bounds"); `trial(E, step, λ)`
// builds one. The Tucker step is walked (kBoundedTrials builds) at `top`, the largest bound
// that could meet the goal; `probe(E, step, bits)` may try other brick edges there and keep the
// best for the builds after it (returning its StepTrial). Then at that step E is bisected: for
// a size the smallest bound within it (E = 0, lossless, where it fits), the next bound down
// walked from there (kBoundedNextTrials, the first at that step) in case it fits at another
// step, else the two mixed; for an error the largest bound within it (E = 0 always is, built
// only where it is the answer), its step walked, and it mixed with the bound above. At most
// kBoundedTrials + ceil(log2(top + 1)) + kBoundedNextTrials + 3 builds and the probe's.
template <class Trial, class Probe, class Trades>
FamilyPath try_bounded_family(const BoundedGoal& goal, double top, DType type, double voxels, Trial&& trial, Probe&& probe,
                              Trades&& trades) {
    BoundedFamily family(type, trial, trades);
    const auto fits = [&](double bound, double at) { return goal.within(family.at(bound, at)); };
    FamilyPath path;
    const double step = path.step = family.walk(top, kBoundedTrials);
    if (const std::optional<StepTrial> t = probe(top, step, family.at(top, step).bits_per_voxel)) family.replace(top, step, *t);
    family.want_trades(true);  // the bisection's files may be mixed
    if (goal.size) {
        if (!fits(top, step)) return path;
        double lo = 0, hi = top;  // hi fits: the smallest bound that fits, at that step
        while (lo < hi) {
            const double mid = std::floor((lo + hi) / 2);
            if (fits(mid, step)) hi = mid;
            else lo = mid + 1;
        }
        path.bound = hi;
        // The next bound down at its own best step nearby (on the LIDC's model 2 at 0.5
        // bits/voxel, E = 5 fitted at 4 times the step the bisection used).
        if (hi == 0) return path;
        const double next = family.walk_from(hi - 1, step, kBoundedNextTrials);
        if (fits(hi - 1, next)) path.walked_step = next;
        else family.mix(hi, step, voxels, goal);
        return path;
    }
    double lo = 0, hi = top + 1;  // lo fits (lossless, built only when it is the answer), hi does not
    if (fits(top, step)) lo = top;
    else hi = top;
    while (hi - lo > 1) {
        const double mid = std::floor((lo + hi) / 2);
        if (fits(mid, step)) lo = mid;
        else hi = mid;
    }
    path.bound = lo;
    if (lo == top) return path;
    const double walked = family.walk_from(lo, step, kBoundedNextTrials);
    if (family.at(lo, walked).bits_per_voxel < family.at(lo, step).bits_per_voxel) path.walked_step = walked;
    family.mix(lo + 1, step, voxels, goal);
    return path;
}

// The error-bounded family on the whole volume after its search on a sample of the slabs
// (docs/decisions.md, "Trials on a sample of the slabs"): from the sample's `path`, the bound
// the whole volume settles on at the sample's step (built from the sample's, moved one at a
// time while the whole volume disagrees), the neighbour bound at the sample's walked step, and
// the two bounds mixed, as try_bounded_family ends. About 5 builds where the family makes 10 to
// 19.
template <class Trial, class Trades>
void verify_bounded_family(const BoundedGoal& goal, double top, DType type, double voxels, Trial&& trial, Trades&& trades,
                           const FamilyPath& path) {
    BoundedFamily family(type, trial, trades);
    family.want_trades(true);  // every file here may be mixed
    double step = path.step;  // the sample's walk always gives one
    const auto fits = [&](double bound) { return goal.within(family.at(bound, step)); };
    if (goal.size) {
        // The smallest bound within the size at the sample's step.
        double b = std::isnan(path.bound) ? top : path.bound;
        while (!fits(b))
            if (++b > top) return;
        while (b > 0 && fits(b - 1)) --b;
        if (b == 0) return;
        if (b == path.bound && !std::isnan(path.walked_step) && goal.within(family.at(b - 1, path.walked_step))) return;
        family.mix(b, step, voxels, goal);
        return;
    }
    // The largest bound within the error at the sample's step (0, lossless, always is: built only
    // where it is the answer).
    double b = std::isnan(path.bound) ? top : path.bound;
    while (b > 0 && !fits(b)) --b;
    while (b < top && fits(b + 1)) ++b;
    if (b == top) return;
    // The sample's walked step, and where the whole volume agrees that it is better (the sample's
    // walk can part near-equal steps the other way), the bounds compared and mixed there.
    if (b == path.bound && !std::isnan(path.walked_step) && family.at(b, path.walked_step).bits_per_voxel < family.at(b, step).bits_per_voxel) {
        step = path.walked_step;
        while (b < top && fits(b + 1)) ++b;
        if (b == top) return;
    }
    family.mix(b + 1, step, voxels, goal);
}

// -d log(rmse) / d log(bits) of the sample's plain files through its last two trials of
// different sizes (the search's last steps, nearest its aim), at least 1.08 (6.5 dB a doubling
// of bits, the brick probe's trade-off) and at most 3; 1.08 without two such trials.
double plain_rmse_slope(const std::vector<StepTrial>& sample) {
    constexpr double kLeast = 6.5 / (20 * 0.30103);  // 6.5 dB a doubling
    double slope = kLeast;
    for (std::size_t i = 0; i + 1 < sample.size(); ++i) {
        const StepTrial &a = sample[sample.size() - 2 - i], &b = sample[sample.size() - 1 - i];
        if (a.bits_per_voxel > 0 && b.bits_per_voxel > 0 && a.rmse > 0 && b.rmse > 0 && a.bits_per_voxel != b.bits_per_voxel) {
            slope = -std::log(b.rmse / a.rmse) / std::log(b.bits_per_voxel / a.bits_per_voxel);
            break;
        }
    }
    return std::clamp(std::isfinite(slope) ? slope : kLeast, kLeast, 3.0);
}

// The brick edge as --brick gives it: model 1's stored edge, model 2's inner one.
std::size_t brick_edge(const ContainerHeader& h) { return h.model == ModelType::global ? h.inner : h.inner + 2 * h.border; }

// The error-bounded mode's brick probe: an error-bounded file is smallest at other edges than a
// plain one (the residual-coded LIDC and embryo at 64^3, 1-10% below model 1's 44^3 and model 2's
// 24^3; the cranium, whose Tucker part carries most, at 44^3 and 24^3; docs/decisions.md,
// "Brick probe of the error-bounded mode"). `options` was built at `step` with its edge (0: the
// model's coded default) into a file of `bits` bits/voxel; `build(options, label)` builds the
// model's other probe edges at that step and returns each CodedBuild. The edge of the smallest
// file is left in `options.brick`; returns its StepTrial where another edge made it. `what`
// begins each message.
template <class Build>
std::optional<StepTrial> bounded_brick_probe(CompressOptions& options, bool global, double step, double bits, Build&& build,
                                             const std::string& what = "error-bounded brick probe") {
    const std::size_t first = options.brick ? options.brick : global ? kCodedGlobalEdge : kCodedBrickEdge;
    std::array<std::size_t, 3> edges{global ? kCodedGlobalEdge : kCodedBrickEdge};
    std::copy_n((global ? kCodedGlobalProbeEdges : kCodedProbeEdges).begin(), 2, edges.begin() + 1);
    std::optional<StepTrial> best;
    std::size_t kept = first;
    for (const std::size_t edge : edges) {
        if (edge == first) continue;
        CompressOptions other = options;
        other.brick = edge;
        const StepTrial t = build(other, fmt::format("error-bounded brick probe, {}^3 (step {:.4g})", edge, step)).trial;
        say(options, fmt::format("{}, max error {:g}, step {:.5g}: {}^3 {:.4f} bits/voxel (best before: {:.4f})", what, options.max_error,
                                 step, edge, t.bits_per_voxel, bits));
        if (t.bits_per_voxel < bits) best = t, bits = t.bits_per_voxel, kept = edge;
    }
    options.brick = kept;
    return best;
}

// The brick probe's trade-off of a trial: PSNR - 6.5 dB per doubling of bits (the
// rate–distortion slope measured near 1 bit/voxel). docs/decisions.md, "Brick probe".
double probe_merit(const StepSearch& search, const StepTrial& t) { return search.psnr(t) - 6.5 * std::log2(t.bits_per_voxel); }

CompressReport compress_coded(const SourceFactory& open, const std::filesystem::path& output, const CompressOptions& o) {
    const bool global = o.model == ModelType::global;
    if (o.rank && !global)
        throw InvalidArgument("--rank has no effect with --psnr, --rmse, --bpv or --step (ranks follow from the target)");
    if (!o.quant.empty()) throw InvalidArgument("--quant has no effect with --psnr, --rmse, --bpv or --step (coefficients are entropy coded)");
    if (o.zstd) throw InvalidArgument("--zstd has no effect with --psnr, --rmse, --bpv or --step (coefficients are entropy coded)");
    if (o.iterations && !global)
        throw InvalidArgument("--iterations has no effect with --psnr, --rmse, --bpv or --step (one HOSVD per brick)");
    if (!o.lod_ranks.empty() && !global) throw InvalidArgument("--lod-ranks is for --model global");
    if (o.max_trials < 1 || o.max_trials > 20) throw InvalidArgument("--max-trials " + std::to_string(o.max_trials) + " outside [1, 20]");
    const std::optional<RateTarget> target = rate_target(o);
    const bool bounded = !std::isnan(o.max_error);
    if (bounded && target)
        throw InvalidArgument("--max-error bounds the error itself: give it alone (the smallest file is searched for) or with --step");
    if (!o.try_error_bounded && !target) throw InvalidArgument("--no-residual is for --psnr, --rmse or --bpv");
    if (o.trial_sample && !target) throw InvalidArgument("--trial-sample is for --psnr, --rmse or --bpv");
    // The bound and the sample type are checked before anything is built; a float bound also
    // against the float spacing of the largest value (one scan of the source).
    double first_residual_step = 0;  // the residual step of the bound: the step walk starts at 16 of them
    if (bounded) {
        const DType type = open_checked(open)->info().dtype;
        first_residual_step = residual_step(o.max_error, type);
        if (dtype_is_float(type)) {
            const ValueRange values = shared_value_range(open, o.communicator);
            (void)residual_step(o.max_error, type, std::max(std::abs(values.min), std::abs(values.max)) + 2 * o.max_error);
        }
    }
    Stopwatch watch;
    std::vector<CodedBuild> builds;
    std::vector<std::filesystem::path> paths;
    // Trial files go when this function leaves, whatever happens; the kept one is renamed first
    // (by rank 0 alone in a distributed build).
    struct Cleanup {
        std::vector<std::filesystem::path>* paths;
        bool root;
        ~Cleanup() {
            if (!root) return;
            for (const auto& p : *paths) {
                std::error_code ignored;
                std::filesystem::remove(p, ignored);
            }
        }
    } cleanup{&paths, is_root(o.communicator)};
    CompressReport r;
    ValueRange range;
    // Model 2's global HOOI does not depend on the step: one per source and options for a search
    // (GlobalHooiCache), the whole volume's and the sample's apart.
    GlobalHooiCache whole_hooi, sample_hooi;
    // A trial build into this writer's own temporary file (the documented
    // <name>.partial-<pid>-<hex> pattern: what a kill leaves behind is recognisable); its index.
    const auto add_trial = [&](const CompressOptions& options, double step, const std::string& label, double finer_lambda = NAN) {
        paths.push_back(shared_temporary_file(output, o.communicator));
        builds.push_back(build_coded(open, options, step, paths.back(), label, builds.empty(), finer_lambda, &whole_hooi));
        return builds.size() - 1;
    };
    // The kept trial becomes the output (rank 0 renames it); the output is there when any rank returns.
    const auto keep_output = [&] {
        if (is_root(o.communicator)) {
            std::filesystem::rename(paths[r.kept], output);
            sync_parent_directory(output);
        }
        if (o.communicator) o.communicator->barrier();
    };
    if (!target && (!bounded || !std::isnan(o.step))) {
        builds.push_back(build_coded(open, o, o.step, output, "compressing", true));
        range = builds[0].report.range;
    } else if (!target) {
        // Error-bounded without a step: the Tucker step that makes the smallest file, from 16
        // residual steps.
        // Only the smallest file so far stays on disk (the first of the smallest, the walk's choice).
        const auto consider = [&](std::size_t i) {
            if (i == 0) return;  // r.kept starts at 0
            const bool smaller = builds[i].file_bytes < builds[r.kept].file_bytes;
            const std::size_t drop = smaller ? r.kept : i;
            if (smaller) r.kept = i;
            if (is_root(o.communicator)) {
                std::error_code ignored;
                std::filesystem::remove(paths[drop], ignored);
            }
        };
        const auto trial = [&](double step) {
            const std::size_t i = add_trial(o, step, fmt::format("trial {} (step {:.4g})", builds.size() + 1, step));
            say(o, fmt::format("trial {}: step {:.5g}: {:.4f} bits/voxel", i + 1, builds[i].trial.step, builds[i].trial.bits_per_voxel));
            consider(i);
            return builds[i].file_bytes;
        };
        const double step = walk_bounded_step(16.0 * first_residual_step, o.max_trials, trial);
        // No edge given: the other edges at the walk's step (bounded_brick_probe).
        if (!o.brick) {
            CompressOptions probed = o;
            (void)bounded_brick_probe(probed, global, step, builds[r.kept].trial.bits_per_voxel,  // the walk's, at `step`
                                      [&](const CompressOptions& other, const std::string& label) -> const CodedBuild& {
                                          const std::size_t i = add_trial(other, step, label);
                                          consider(i);
                                          return builds[i];
                                      });
        }
        // r.kept: the smallest file (the walk's own choice, or a probe's: the first of the smallest).
        range = builds[r.kept].report.range;  // the build's scan of the source (every rank's in a distributed one)
        say(o, fmt::format("kept trial {}: {}^3 bricks, step {:.5g}, {:.4f} bits/voxel", r.kept + 1, brick_edge(builds[r.kept].header),
                           builds[r.kept].trial.step, builds[r.kept].trial.bits_per_voxel));
        keep_output();
    } else {
        range = shared_value_range(open, o.communicator);
        StepSearch search(*target, range.max - range.min, o.max_trials);
        // The largest stored edge a trial may build: --brick (model 2: inner, + 2 borders) or the
        // probes' largest, 64.
        const std::size_t largest_edge = (o.brick ? o.brick : 64) + (global ? 2 * (o.border_given ? o.border : 2) : 0);
        search.set_min_step(finest_step(range, largest_edge));
        CompressOptions chosen = o;
        std::vector<std::filesystem::path> probes;  // removed when this function leaves, as the trials are
        Cleanup probe_cleanup{&probes, is_root(o.communicator)};
        // A large volume: the brick probe and the step search on a sample of its slabs first,
        // then the whole volume from the step the sample points to (docs/decisions.md, "Trials
        // on a sample of the slabs").
        r.sample_stride = o.trial_sample ? o.trial_sample : auto_trial_sample(open_source(open)->dims());
        const SourceFactory sampled = [&] { return sample_slabs(open_source(open), kTrialSampleSlab, r.sample_stride); };
        std::vector<std::filesystem::path> sample_paths;  // a sample's file goes when it is measured
        Cleanup sample_cleanup{&sample_paths, is_root(o.communicator)};
        const auto sample_build = [&](const CompressOptions& options, double step, const std::string& label, double finer_lambda) {
            sample_paths.push_back(shared_temporary_file(output, o.communicator));
            CodedBuild b = build_coded(sampled, options, step, sample_paths.back(), "sample " + label, false, finer_lambda, &sample_hooi);
            if (is_root(o.communicator)) {
                std::error_code ignored;
                std::filesystem::remove(sample_paths.back(), ignored);
            }
            r.sample_trials.push_back(b.trial);
            return b;
        };
        std::vector<StepTrial> sample_plain;  // the sample's plain trials at the chosen edge
        if (r.sample_stride > 1) {
            StepSearch pre(*target, range.max - range.min, o.max_trials);
            pre.set_min_step(search.min_step());
            const auto sample_trial = [&](const CompressOptions& options, double step, const std::string& label) {
                return sample_build(options, step, label, NAN).trial;
            };
            if (!o.brick) {
                const double step = pre.next_step();
                std::optional<StepTrial> best;
                std::string tried;
                for (const std::size_t edge : global ? std::array{kCodedGlobalEdge, kCodedGlobalProbeEdges[0], kCodedGlobalProbeEdges[1]}
                                                     : std::array{kCodedBrickEdge, kCodedProbeEdges[0], kCodedProbeEdges[1]}) {
                    CompressOptions other = chosen;
                    other.brick = edge;
                    const StepTrial t = sample_trial(other, step, fmt::format("brick probe, {}^3 (step {:.4g})", edge, step));
                    tried += fmt::format("{}{}^3 {:.2f} dB at {:.4f}", tried.empty() ? "" : ", ", edge, pre.psnr(t), t.bits_per_voxel);
                    if (!best || probe_merit(pre, t) > probe_merit(pre, *best)) best = t, chosen.brick = edge;
                }
                pre.record(*best);
                say(o, fmt::format("sample trial 1, brick probe at step {:.5g}: {}: bricks of {}^3", step, tried, chosen.brick));
            }
            for (bool done = !pre.trials().empty() && (pre.meets(pre.trials().back()) || pre.exhausted()); !done;) {
                const double step = pre.next_step();
                const StepTrial t = sample_trial(chosen, step, fmt::format("trial {} (step {:.4g})", pre.trials().size() + 1, step));
                say(o, fmt::format("sample trial {}: step {:.5g}: {:.2f} dB PSNR, rmse {:.5g}, {:.4f} bits/voxel", pre.trials().size() + 1,
                                   t.step, pre.psnr(t), t.rmse, t.bits_per_voxel));
                done = pre.record(t) || pre.exhausted();
            }
            search.set_prior(pre.trials());
            sample_plain = pre.trials();
            say(o, fmt::format("{} sample builds on 1 in {} of the {}-slice slabs; the whole volume from step {:.5g}", r.sample_trials.size(),
                               r.sample_stride, kTrialSampleSlab, search.next_step()));
        }
        if (!o.brick && r.sample_stride == 1) {
            // The brick probe: trial 1 at every edge and the same step; the search goes on with
            // the edge of the best trade-off (probe_merit).
            // Model 1's edges are stored edges, model 2's inner ones (as --brick).
            const double step = search.next_step();
            const auto merit = [&](const StepTrial& t) { return probe_merit(search, t); };
            const std::size_t first_edge = global ? kCodedGlobalEdge : kCodedBrickEdge;
            chosen.brick = first_edge;
            add_trial(chosen, step, fmt::format("trial 1, {}^3 (step {:.4g})", first_edge, step));
            std::string tried = fmt::format("{}^3 {:.2f} dB at {:.4f} bits/voxel", first_edge, search.psnr(builds[0].trial),
                                            builds[0].trial.bits_per_voxel);
            for (const std::size_t edge : global ? kCodedGlobalProbeEdges : kCodedProbeEdges) {
                CompressOptions other = chosen;
                other.brick = edge;
                probes.push_back(shared_temporary_file(output, o.communicator));
                CodedBuild probe = build_coded(open, other, step, probes.back(), fmt::format("brick probe, {}^3 (step {:.4g})", edge, step), true,
                                               NAN, &whole_hooi);
                tried += fmt::format(", {}^3 {:.2f} dB at {:.4f}", edge, search.psnr(probe.trial), probe.trial.bits_per_voxel);
                // The build not kept is recorded; the kept one's file becomes trial 1's.
                const bool better = merit(probe.trial) > merit(builds[0].trial);
                const StepTrial& dropped = better ? builds[0].trial : probe.trial;
                r.probes.push_back({better ? chosen.brick : edge, search.psnr(dropped), dropped.bits_per_voxel});
                if (better) {
                    std::swap(paths.back(), probes.back());
                    builds.back() = std::move(probe);
                    chosen.brick = edge;
                }
            }
            say(o, fmt::format("trial 1, brick probe at step {:.5g}: {}: bricks of {}^3", step, tried, chosen.brick));
        }
        // Says and records the newest build; true when the search stops there.
        const auto record = [&] {
            const StepTrial& t = builds.back().trial;
            say(o, fmt::format("trial {}: step {:.5g}: {:.2f} dB PSNR, rmse {:.5g}, {:.4f} bits/voxel", builds.size(), t.step,
                               search.psnr(t), t.rmse, t.bits_per_voxel));
            return search.record(t) || search.exhausted();
        };
        // A size target on a sample whose plain file is within a few sample units tries the
        // error-bounded family, whose files there are often far better at the same size (the
        // stack at 0.5 bits/voxel: 48.6 against 45.4 dB): the plain search stops at its first
        // whole file within the size, and is finished after the family only where the family's
        // best is not clearly better (docs/decisions.md, "Trials on a sample of the slabs").
        const auto may_defer = [&] {
            if (target->kind != RateTarget::Kind::bits_per_voxel || r.sample_stride == 1 || !o.try_error_bounded ||
                !std::isnan(o.max_error) || builds.empty())
                return false;
            const DType type = builds.back().header.dtype;
            const StepTrial& last = builds.back().trial;
            return !dtype_is_float(type) && residual_supports(type) && search.within(last) && last.rmse <= kBoundedTryRmse;
        };
        bool done = !builds.empty() && record(), deferred = false;
        while (!done && !(deferred = may_defer())) {
            const double step = search.next_step();
            add_trial(chosen, step, fmt::format("trial {} (step {:.4g})", builds.size() + 1, step));
            done = record();
        }
        // Where no plain trial is within the constraint (an error below what the finest step
        // reaches), the error-bounded family may still be (E = 0 is lossless); else the
        // closest trial is named.
        const auto unreached = [&] {
            for (const StepTrial& t : search.trials())
                if (t.step == search.min_step())
                    return InvalidArgument(fmt::format("{} is out of reach: the finest step tamr codes ({:.3g}) gives {:.2f} dB at {:.4f} bits/voxel",
                                                       target->to_string(), t.step, search.psnr(t), t.bits_per_voxel));
            // Stopped before its budget: the next step was one built before (the file or the error
            // stopped moving: a constant volume, or its header and index alone above the budget).
            if (search.trials().size() < o.max_trials)
                return InvalidArgument(fmt::format("{} is out of reach: other steps change nothing (the closest: {:.2f} dB at {:.4f} bits/voxel)",
                                                   target->to_string(), search.psnr(builds.back().trial), builds.back().trial.bits_per_voxel));
            return InvalidArgument(fmt::format("{} not reached in {} trials (the closest: {:.2f} dB at {:.4f} bits/voxel)",
                                               target->to_string(), builds.size(), search.psnr(builds.back().trial),
                                               builds.back().trial.bits_per_voxel));
        };
        const auto best = search.best();
        r.kept = best ? *best : builds.size() - 1;
        r.target_met = best && search.meets(builds[r.kept].trial);
        const DType type = builds[r.kept].header.dtype;
        const bool bounded_family = o.try_error_bounded && std::isnan(o.max_error) && !dtype_is_float(type) && residual_supports(type);
        if (!best && !(bounded_family && target->kind != RateTarget::Kind::bits_per_voxel)) throw unreached();
        if (bounded_family) {
            std::size_t plain = r.kept;  // within the constraint where `best`
            const bool size_target = target->kind == RateTarget::Kind::bits_per_voxel;
            // Within the constraint, the plain search's choice included: for a size, the lowest
            // error (of equal errors, as lossless files have, the smallest); for an error, the
            // smallest file.
            const auto better = [&](const StepTrial& a, const StepTrial& b) {
                if (!size_target) return a.bits_per_voxel < b.bits_per_voxel;
                return a.rmse < b.rmse || (a.rmse == b.rmse && a.bits_per_voxel < b.bits_per_voxel);
            };
            // Each bounded build is kept on disk only while it is the best within the constraint
            // so far (the family makes up to about 20): a file that cannot be kept goes at once.
            const auto consider = [&](std::size_t i) {
                const StepTrial& kept = builds[r.kept].trial;
                const bool best = search.within(builds[i].trial) && (!search.within(kept) || better(builds[i].trial, kept));
                const std::size_t drop = best ? (r.kept == plain ? builds.size() : r.kept) : i;
                if (best) r.kept = i;
                if (drop < builds.size() && is_root(o.communicator)) {
                    std::error_code ignored;
                    std::filesystem::remove(paths[drop], ignored);
                }
            };
            CompressOptions bounded_options = chosen;
            const auto bounded_trial = [&](double bound, double step, double lambda, bool trades) {
                bounded_options.max_error = bound;
                const bool mixed = std::isfinite(lambda);
                const std::string mix = mixed ? fmt::format(" or {:g} where it pays at {:.4g}", bound - 1, lambda) : "";
                const std::size_t i = add_trial(bounded_options, step,
                                                fmt::format("error-bounded trial {} (max error {:g}{})", builds.size() + 1, bound, mix),
                                                mixed ? lambda : trades ? INFINITY : NAN);
                const StepTrial t = builds[i].trial;
                say(o, fmt::format("trial {}: max error {:g}{}, step {:.5g}: {:.2f} dB PSNR, {:.4f} bits/voxel", i + 1, bound, mix, t.step,
                                   search.psnr(t), t.bits_per_voxel));
                consider(i);
                return t;
            };
            // No edge given: the family's own brick probe at its first walk's step (its best edge
            // need not be the plain search's).
            const auto probe = [&](double bound, double step, double bits) -> std::optional<StepTrial> {
                if (o.brick) return std::nullopt;
                bounded_options.max_error = bound;
                return bounded_brick_probe(bounded_options, global, step, bits,
                                           [&](const CompressOptions& other, const std::string& label) -> const CodedBuild& {
                                               const std::size_t i = add_trial(other, step, label);
                                               consider(i);
                                               return builds[i];
                                           });
            };
            // The last build's trades for mixed bounds.
            const auto trades = [&] { return builds.back().report.finer_trades; };
            BoundedGoal goal;
            goal.size = size_target;
            goal.limit = size_target ? target->value : search.rmse_cap();
            goal.within = [&](const StepTrial& t) { return search.within(t); };
            // Where it may pay: a plain file within a few sample units of the source (a size), or
            // a cap of at most that many (an error); the largest bound that could meet the goal.
            const double rmse = size_target ? builds[plain].trial.rmse : goal.limit;
            const double top = BoundedFamily<decltype(bounded_trial)>::largest_bound(rmse);
            const double voxels = double(builds[plain].report.source_voxels);
            if (rmse <= kBoundedTryRmse && r.sample_stride == 1) {  // a lossless plain file too: a bounded lossless one is smaller
                try_bounded_family(goal, top, type, voxels, bounded_trial, probe, trades);
            } else if (rmse <= kBoundedTryRmse) {
                // On the sample first (its own brick probe included), then the whole volume from
                // where the sample's search went (verify_bounded_family).
                CompressOptions sample_options = chosen;
                BuildReport last;  // the last sample build's: its trades, its voxels
                const auto sample_bounded = [&](double bound, double step, double lambda, bool trades) {
                    sample_options.max_error = bound;
                    const bool mixed = std::isfinite(lambda);
                    const std::string mix = mixed ? fmt::format(" or {:g} where it pays at {:.4g}", bound - 1, lambda) : "";
                    CodedBuild b = sample_build(sample_options, step, fmt::format("error-bounded trial (max error {:g}{})", bound, mix),
                                                mixed ? lambda : trades ? INFINITY : NAN);
                    say(o, fmt::format("sample trial {}: max error {:g}{}, step {:.5g}: {:.2f} dB PSNR, {:.4f} bits/voxel",
                                       r.sample_trials.size(), bound, mix, b.trial.step, search.psnr(b.trial), b.trial.bits_per_voxel));
                    last = std::move(b.report);
                    return b.trial;
                };
                const auto sample_probe = [&](double bound, double step, double bits) -> std::optional<StepTrial> {
                    if (o.brick) return std::nullopt;
                    sample_options.max_error = bound;
                    return bounded_brick_probe(
                        sample_options, global, step, bits,
                        [&](const CompressOptions& other, const std::string& label) { return sample_build(other, step, label, NAN); },
                        "sample error-bounded brick probe");
                };
                // A size is aimed at on the sample as much above or below the goal as the sample's
                // plain files ran against the whole volume's (docs/decisions.md, "Trials on a
                // sample of the slabs"): the whole volume's verification then starts at the bound
                // it will keep, not one or two away.
                BoundedGoal sample_goal = goal;
                if (size_target) {
                    sample_goal.limit = goal.limit / sample_bits_ratio(sample_plain, builds[plain].trial);
                    sample_goal.within = [limit = sample_goal.limit](const StepTrial& t) { return t.bits_per_voxel <= limit; };
                    if (sample_goal.limit != goal.limit)
                        say(o, fmt::format("the sample's files ran {:.3f} times the whole volume's: its error-bounded trials aim at {:.4f} bits/voxel",
                                           goal.limit / sample_goal.limit, sample_goal.limit));
                }
                const Dims3 dims = open_source(sampled)->dims();
                const FamilyPath path = try_bounded_family(sample_goal, top, type, double(dims[0]) * double(dims[1]) * double(dims[2]),
                                                           sample_bounded, sample_probe, [&] { return last.finer_trades; });
                bounded_options.brick = sample_options.brick;  // the sample's probe's edge
                say(o, std::isnan(path.bound)
                           ? fmt::format("error-bounded trials on the sample: none within at max error {:g}; the whole volume there", top)
                           : fmt::format("error-bounded trials on the sample: max error {:g} at step {:.5g}, {}^3 bricks; the whole volume from there",
                                         path.bound, path.step, bounded_options.brick ? bounded_options.brick : brick_edge(builds[plain].header)));
                verify_bounded_family(goal, top, type, voxels, bounded_trial, trades, path);
            }
            if (deferred) {
                // The plain file at the size, predicted from the first one within it along the
                // sample's rate–distortion slope (at least 6.5 dB a doubling, so rather too good):
                // the plain search is finished unless the family's best is 1 dB better than that.
                const StepTrial& first = builds[plain].trial;
                const double predicted = first.rmse * std::pow(target->value / first.bits_per_voxel, -plain_rmse_slope(sample_plain));
                const StepTrial& kept = builds[r.kept].trial;
                if (r.kept == plain || !(kept.rmse < predicted * std::pow(10.0, -1.0 / 20))) {
                    say(o, fmt::format("the plain search goes on: the error-bounded files are not 1 dB better than the plain one "
                                       "would be at {} (about {:.2f} dB)",
                                       target->to_string(), search.psnr(StepTrial{0, predicted, 0})));
                    std::vector<std::size_t> plain_builds{plain};  // search.trials()' builds from here on
                    for (bool finished = false; !finished;) {
                        const double step = search.next_step();
                        plain_builds.push_back(add_trial(chosen, step, fmt::format("trial {} (step {:.4g})", builds.size() + 1, step)));
                        finished = record();
                        consider(plain_builds.back());
                    }
                    const std::size_t before = search.trials().size() - plain_builds.size();
                    if (const auto b = search.best(); b && *b >= before) plain = plain_builds[*b - before];
                    if (std::isnan(builds[r.kept].trial.max_error)) plain = r.kept;  // consider's choice stands
                    if (r.kept == plain) r.target_met = search.meets(builds[plain].trial);
                } else {
                    say(o, fmt::format("the plain search stops at trial {}: the error-bounded file is {} than the plain one would be "
                                       "at {} (about {:.2f} dB)",
                                       plain + 1, kept.rmse > 0 ? fmt::format("{:.2f} dB better", 20 * std::log10(predicted / kept.rmse)) : "lossless, better",
                                       target->to_string(), search.psnr(StepTrial{0, predicted, 0})));
                }
            }
            if (r.kept == plain && !best) throw unreached();
            if (r.kept != plain) {
                // Within the constraint and better than the plain file at it: a bounded file is not
                // held to the plain search's window (its error moves in steps of the bound).
                const StepTrial& kept = builds[r.kept].trial;
                r.target_met = true;
                say(o, fmt::format("kept the error-bounded trial {}: max error {:g}{}, {}^3 bricks: {:.2f} dB at {:.4f} bits/voxel{} "
                                   "(plain: {:.2f} dB at {:.4f})",
                                   r.kept + 1, kept.max_error, std::isnan(kept.finer_lambda) ? "" : fmt::format(" (or {:g} by brick)", kept.max_error - 1),
                                   brick_edge(builds[r.kept].header), search.psnr(kept), kept.bits_per_voxel,
                                   size_target || search.meets(kept) ? "" : ", outside the plain search's window",
                                   search.psnr(builds[plain].trial), builds[plain].trial.bits_per_voxel));
            }
        }
        if (!r.target_met)
            say(o, fmt::format("warning: {} not met within its window in {} trials; kept the closest within it", target->to_string(),
                               builds.size()));
        keep_output();
    }
    const CodedBuild& b = builds[r.kept];
    for (const CodedBuild& t : builds) r.trials.push_back(t.trial);
    if (target) r.target = target->to_string();
    r.header = b.header;
    r.build = b.report;
    r.seconds = b.seconds;
    r.total_seconds = watch.seconds();
    r.max_error = b.trial.max_error;
    r.level0_rmse = b.trial.rmse;
    r.level0_psnr = b.trial.rmse > 0 ? 20 * std::log10((range.max - range.min) / b.trial.rmse) : INFINITY;
    r.file_bytes = b.file_bytes;
    return r;
}

// Under an address-space limit a pool thread maps about kThreadAddressSpace (its OpenBLAS buffer
// most of it), and where an OpenBLAS buffer does not fit OpenBLAS retries the mapping forever: a
// build whose threads do not fit is refused (docs/decisions.md, "OpenBLAS under an address-space
// limit"). `given`: the thread count was asked for (--threads), not the pool's as it is.
void check_threads_within_address_space(std::size_t threads, bool given) {
    const std::size_t fit = threads_within_address_space();
    if (threads <= fit) return;
    const std::string what =
        given ? fmt::format("--threads {}", threads) : fmt::format("{} threads (the thread pool's)", threads);
    throw InvalidArgument(fmt::format("{}: every thread maps about {} MiB of address space ({} of them OpenBLAS's buffer), and "
                                      "the address-space limit ({} MiB, `ulimit -v`) leaves room for {}",
                                      what, kThreadAddressSpace >> 20, kBlasBufferBytes >> 20, address_space_limit() >> 20,
                                      fit ? fmt::format("{}: use --threads {} or raise the limit", fit, fit) : std::string("none: raise the limit")));
}

}  // namespace

std::size_t auto_trial_sample(const Dims3& dims) {
    const std::size_t slabs = (dims[2] + kTrialSampleSlab - 1) / kTrialSampleSlab;
    if (double(dims[0]) * double(dims[1]) * double(dims[2]) < double(std::uint64_t{1} << 26) || slabs < 8) return 1;
    return std::min<std::size_t>(8, slabs / 2);
}

CompressReport compress(const SourceFactory& open, const std::filesystem::path& output, const CompressOptions& o) {
    if (o.model != ModelType::bricked && o.model != ModelType::global) throw InvalidArgument("compress: unknown model");
    if (o.brick && o.brick < 8) throw InvalidArgument("--brick " + std::to_string(o.brick) + " is below 8");
    if (o.threads > ThreadPool::kMaxThreads)
        throw InvalidArgument("--threads " + std::to_string(o.threads) + " above " + std::to_string(ThreadPool::kMaxThreads));
    if (o.threads) {
        check_threads_within_address_space(o.threads, true);
        set_default_thread_count(o.threads);
        set_blas_threads(blas_threads_beside(o.threads));
    } else if (address_space_limit()) {  // the pool as it is (the Python module sizes it around the call)
        const std::size_t pool = default_thread_pool().size();
        check_threads_within_address_space(pool, false);
        if (const int blas = blas_threads_beside(pool); blas < blas_threads()) set_blas_threads(blas);
    }
    if (o.coded()) return compress_coded(open, output, o);
    if (o.factor_scale != 1 || o.deadzone != kCodedDeadzone || o.level_growth != 2 || o.rdo != kCodedRdo)
        throw InvalidArgument("--factor-scale, --deadzone, --rdo and --level-growth need --psnr, --rmse, --bpv or --step");
    if (!o.try_error_bounded) throw InvalidArgument("--no-residual is for --psnr, --rmse or --bpv");
    if (o.trial_sample) throw InvalidArgument("--trial-sample is for --psnr, --rmse or --bpv");
    return o.model == ModelType::global ? compress_global(open, output, o) : compress_bricked(open, output, o);
}

CompressReport compress(const std::string& input, const std::filesystem::path& output, const CompressOptions& options,
                        const OpenOptions& open) {
    return compress([&] { return open_volume(input, open); }, output, options);
}

CompressReport compress(const ArrayView& array, const std::filesystem::path& output, const CompressOptions& options) {
    make_array_source(array);  // validates before anything is written
    return compress([&] { return make_array_source(array); }, output, options);
}

}  // namespace tamr
