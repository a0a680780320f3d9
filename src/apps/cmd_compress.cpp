// tamr compress: a volume into a .tamr multiresolution container (model 1: bricked TA octree;
// model 2: global mipmapped TA bases with per-brick cores).

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <numeric>
#include <optional>
#include <thread>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/codec/step_search.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr::cli {

namespace {

struct CompressOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::string model = "bricked";
    std::size_t brick = 0;       // 0: 32 (bricked) or 64 (global)
    std::size_t rank = 0;        // 0: 16 (bricked) or 32 (global)
    std::size_t border = 6;      // global only
    bool border_given = false;   // else 2 in the rate–distortion mode (its bytes: (B+2W)^3 per core)
    std::string lod_ranks;       // global only
    std::string block_order = "weighted";
    std::string quant;
    bool zstd = false;
    std::size_t threads = 0;
    std::size_t iterations = 0;  // 0: 1 sweep per brick (bricked) or 2 passes (global)
    std::uint64_t seed = 1;
    std::string init = "random";  // global only
    // Rate–distortion mode: one of these (or --step) instead of --rank / --quant.
    double psnr = NAN, rmse = NAN, bits_per_voxel = NAN, step = NAN;
    double factor_scale = 1, deadzone = 0.1, level_growth = 2;
    std::size_t max_trials = 8;

    bool coded() const { return !std::isnan(psnr) || !std::isnan(rmse) || !std::isnan(bits_per_voxel) || !std::isnan(step); }
};

// The target of a coded build; throws InvalidArgument unless exactly one is given.
std::optional<RateTarget> rate_target(const CompressOptions& o) {
    std::vector<RateTarget> given;
    if (!std::isnan(o.psnr)) given.push_back({RateTarget::Kind::psnr, o.psnr});
    if (!std::isnan(o.rmse)) given.push_back({RateTarget::Kind::rmse, o.rmse});
    if (!std::isnan(o.bits_per_voxel)) given.push_back({RateTarget::Kind::bits_per_voxel, o.bits_per_voxel});
    if (given.size() + (std::isnan(o.step) ? 0 : 1) > 1) throw InvalidArgument("give one of --psnr, --rmse, --bpv and --step");
    if (!std::isnan(o.step) && !(o.step > 0 && std::isfinite(o.step))) throw InvalidArgument("--step must be finite and > 0");
    if (given.empty()) return std::nullopt;
    return given[0];
}

std::vector<std::uint32_t> parse_rank_list(const std::string& text) {
    std::vector<std::uint32_t> out;
    for (const std::size_t v : parse_size_list(text, "--lod-ranks")) out.push_back(static_cast<std::uint32_t>(v));
    return out;
}

void print_levels(const Octree& octree, const BuildReport& report) {
    std::printf("  level  dims            bricks  constant\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        std::printf("  %-5zu  %-14s  %6llu  %8llu\n", l, dims_to_string(octree.level_dims(l)).c_str(),
                    static_cast<unsigned long long>(report.bricks_per_level[l]),
                    static_cast<unsigned long long>(report.constant_per_level[l]));
}

void print_summary(const CompressOptions& o, const ContainerHeader& header, const BuildReport& report, double total) {
    const double file_bytes = double(std::filesystem::file_size(o.output));
    const double voxels = double(report.source_voxels);
    const double source_bytes = voxels * double(dtype_size(header.dtype));
    std::printf("  file %.2f MB, %.4f bytes per voxel, ratio %.1f:1 against the %s source\n", file_bytes / 1e6,
                file_bytes / voxels, source_bytes / file_bytes, std::string(dtype_name(header.dtype)).c_str());
    std::printf("  %.2f s, %.1f MB/s of input\n", total, source_bytes / 1e6 / total);
}

void run_compress_global(const CompressOptions& o) {
    auto source = open_input(o.input, o.in);
    refuse_huge_values(*source);
    GlobalBuildOptions options;
    options.inner = o.brick ? o.brick : 64;
    options.border = o.border;
    // A volume smaller than R has bases of a lower rank: build (and record) that one.
    options.rank = global_bases_rank(source->dims(), o.rank ? o.rank : 32);
    if (!o.lod_ranks.empty()) options.lod_ranks = parse_rank_list(o.lod_ranks);
    else options.lod_ranks = default_lod_ranks(options.rank);
    // Model 2's bases are float32: a factor setting would be recorded but change nothing.
    if (o.quant.find("U:") != std::string::npos)
        throw InvalidArgument("--quant '" + o.quant + "': the U: part has no effect with --model global (its bases are "
                              "float32); give only the core part, e.g. --quant B:8logs+");
    if (!o.quant.empty()) options.quantization = parse_quantization_scheme(o.quant);
    options.payload.lossless = o.zstd;
    options.hooi.iterations = o.iterations ? o.iterations : 2;
    options.hooi.seed = o.seed;
    if (o.init != "random" && o.init != "hosvd") throw InvalidArgument("--init " + o.init + " is neither random nor hosvd");
    options.hooi.init = o.init == "hosvd" ? Init::hosvd : Init::random;
    if (o.block_order != "weighted" && o.block_order != "plain")
        throw InvalidArgument("--block-order " + o.block_order + " is neither weighted nor plain");
    options.bases.weighted = o.block_order == "weighted";
    const ContainerHeader header = container_header(source->info(), options);
    ContainerWriter writer(o.output, header);
    const Octree octree = header.octree();
    log_info(fmt::format("{} {} {} -> {}: model 2, {} levels, {} bricks of {}^3 (+{} border), rank {}, {}", o.input,
                         dims_to_string(header.dims), dtype_name(header.dtype), o.output, octree.level_count(),
                         octree.total_bricks(), options.inner, options.border, options.rank, options.quantization.name()));
    const std::size_t depth = header.dims[2];
    const std::size_t passes = options.hooi.iterations + (options.hooi.init == Init::hosvd ? 1 : 0);
    Progress hooi_progress("global HOOI", passes * depth, "slices");
    std::size_t hooi_reported = 0;
    options.hooi.progress = [&](std::size_t pass, std::size_t, std::size_t done, std::size_t) {
        const std::size_t now = (pass - 1) * depth + done;
        hooi_progress.advance(now - hooi_reported);
        hooi_reported = now;
    };
    std::unique_ptr<Progress> progress;
    std::uint64_t reported = 0;
    options.progress = [&](std::uint64_t done, std::uint64_t total, std::uint64_t) {
        if (!progress) {
            hooi_progress.finish();
            progress = std::make_unique<Progress>("compressing", total, "bricks");
        }
        progress->advance(done - reported);
        reported = done;
    };
    Stopwatch watch;
    const BuildReport report = build_global(*source, writer, options);
    writer.finish();
    if (progress) progress->finish();
    const double total = watch.seconds();
    std::printf("tamr compress: %s -> %s (model 2, global bases)\n", o.input.c_str(), o.output.c_str());
    print_levels(octree, report);
    std::printf("  global HOOI fit per pass:");
    for (const double f : report.fits) std::printf(" %.5f", f);
    std::printf(" (the last: the final bases)\n");
    print_summary(o, header, report, total);
    std::printf("  phases: hooi %.2f s, bases %.2f s, read %.2f s, global core %.2f s; cores %.2f, encode %.2f, lod %.2f "
                "(thread seconds)\n",
                report.times.get("hooi"), report.times.get("bases"), report.times.get("read"), report.times.get("global core"),
                report.times.get("cores"), report.times.get("encode"), report.times.get("lod"));
}

// A coded build (rate–distortion mode) at one step into `path`.
struct CodedBuild {
    StepTrial trial;
    BuildReport report;
    double seconds = 0;
};

CodedBuild build_coded(const CompressOptions& o, double step, const std::filesystem::path& path, const std::string& label) {
    auto source = open_input(o.input, o.in);
    refuse_huge_values(*source);
    const bool global = o.model == "global";
    BrickedBuildOptions bricked;
    GlobalBuildOptions model2;
    if (global) {
        model2.inner = o.brick ? o.brick : 64;
        model2.border = o.border_given ? o.border : 2;
        // The bases span every row block at full rank unless --rank asks for fewer columns.
        const std::size_t edge = model2.inner + 2 * model2.border;
        model2.rank = global_bases_rank(source->dims(), std::min(o.rank ? o.rank : edge, edge));
        model2.lod_ranks = o.lod_ranks.empty() ? default_lod_ranks(model2.rank) : parse_rank_list(o.lod_ranks);
        model2.hooi.iterations = o.iterations ? o.iterations : 2;
        model2.hooi.seed = o.seed;
        model2.step = {step, o.factor_scale, o.deadzone};
        model2.level_step_growth = o.level_growth;
    } else {
        bricked.border = 2;
        bricked.inner = (o.brick ? o.brick : 64) - 2 * bricked.border;
        bricked.step = {step, o.factor_scale, o.deadzone};
        bricked.level_step_growth = o.level_growth;
    }
    const ContainerHeader header = global ? container_header(source->info(), model2) : container_header(source->info(), bricked);
    ContainerWriter writer(path, header);
    const Octree octree = header.octree();
    Progress progress(label, octree.total_bricks(), "bricks");
    std::uint64_t reported = 0;
    const auto on_progress = [&](std::uint64_t done, std::uint64_t, std::uint64_t) {
        progress.advance(done - reported);
        reported = done;
    };
    bricked.progress = model2.progress = on_progress;
    Stopwatch watch;
    CodedBuild out;
    out.report = global ? build_global(*source, writer, model2) : build_bricked(*source, writer, bricked);
    writer.finish();
    progress.finish();
    out.seconds = watch.seconds();
    const double voxels = double(out.report.source_voxels);
    out.trial = {step, std::sqrt(out.report.level0_squared_error / voxels), 8.0 * double(std::filesystem::file_size(path)) / voxels};
    return out;
}

void run_compress_coded(const CompressOptions& o) {
    if (o.rank && o.model != "global")
        throw InvalidArgument("--rank has no effect with --psnr, --rmse, --bpv or --step (ranks follow from the target)");
    if (!o.quant.empty()) throw InvalidArgument("--quant has no effect with --psnr, --rmse, --bpv or --step (coefficients are entropy coded)");
    if (o.zstd) throw InvalidArgument("--zstd has no effect with --psnr, --rmse, --bpv or --step (coefficients are entropy coded)");
    if (o.iterations && o.model != "global")
        throw InvalidArgument("--iterations has no effect with --psnr, --rmse, --bpv or --step (one HOSVD per brick)");
    if (!o.lod_ranks.empty() && o.model != "global") throw InvalidArgument("--lod-ranks is for --model global");
    const std::optional<RateTarget> target = rate_target(o);
    const std::filesystem::path output = o.output;
    Stopwatch watch;
    std::vector<CodedBuild> builds;
    std::vector<std::filesystem::path> paths;
    // Trials are this writer's own temporary files (the documented <name>.partial-<pid>-<hex>
    // pattern: what a kill leaves behind is recognisable).
    const auto trial_path = [&](std::size_t) { return reserve_temporary_file(output); };
    // Trial files go when this function leaves, whatever happens; the kept one is renamed first.
    struct Cleanup {
        std::vector<std::filesystem::path>* paths;
        ~Cleanup() {
            for (const auto& p : *paths) {
                std::error_code ignored;
                std::filesystem::remove(p, ignored);
            }
        }
    } cleanup{&paths};
    std::size_t kept = 0;
    ValueRange range;
    if (!target) {
        builds.push_back(build_coded(o, o.step, output, "compressing"));
        range = builds[0].report.range;
    } else {
        {
            auto source = open_input(o.input, o.in);
            range = source->value_range();
        }
        StepSearch search(*target, range.max - range.min, o.max_trials);
        while (true) {
            const double step = search.next_step();
            paths.push_back(trial_path(paths.size()));
            builds.push_back(build_coded(o, step, paths.back(),
                                                 fmt::format("trial {} (step {:.4g})", builds.size() + 1, step)));
            const StepTrial& t = builds.back().trial;
            log_info(fmt::format("trial {}: step {:.5g}: {:.2f} dB PSNR, rmse {:.5g}, {:.4f} bits/voxel", builds.size(), step,
                                 search.psnr(t), t.rmse, t.bits_per_voxel));
            if (search.record(t) || search.exhausted()) break;
        }
        const auto best = search.best();
        if (!best)
            throw InvalidArgument(fmt::format("{} not reached in {} trials (the closest: {:.2f} dB at {:.4f} bits/voxel)",
                                              target->to_string(), builds.size(), search.psnr(builds.back().trial),
                                              builds.back().trial.bits_per_voxel));
        kept = *best;
        if (!search.meets(builds[kept].trial))
            std::fprintf(stderr, "tamr: warning: %s not met within its window in %zu trials; kept the closest within it\n",
                         target->to_string().c_str(), builds.size());
        std::filesystem::rename(paths[kept], output);
        sync_parent_directory(output);
    }
    const CodedBuild& b = builds[kept];
    const double psnr = b.trial.rmse > 0 ? 20 * std::log10((range.max - range.min) / b.trial.rmse) : INFINITY;
    std::printf("tamr compress: %s -> %s (model %d, coded: step %.5g%s)\n", o.input.c_str(), o.output.c_str(),
                o.model == "global" ? 2 : 1, b.trial.step,
                target ? (", target " + target->to_string()).c_str() : "");
    auto reader = ContainerReader::open(output);
    print_levels(reader->octree(), b.report);
    const std::uint64_t constant = std::accumulate(b.report.constant_per_level.begin(), b.report.constant_per_level.end(), std::uint64_t{0});
    const double coded_bricks = std::max(1.0, double(reader->brick_count() - constant));
    std::printf("  level 0: PSNR %.2f dB, rmse %.5g (as extracted, full rank); %.4f bits/voxel; mean max-rank %.1f over coded bricks\n",
                psnr, b.trial.rmse, b.trial.bits_per_voxel, double(b.report.rank_sum) / coded_bricks);
    if (builds.size() > 1) std::printf("  %zu trial builds, %.2f s in all\n", builds.size(), watch.seconds());
    print_summary(o, reader->header(), b.report, b.seconds);
    std::printf("  read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds)\n", b.report.times.get("read"),
                b.report.times.get("decompose"), b.report.times.get("encode"), b.report.times.get("reconstruct"));
}

void run_compress(const CompressOptions& o) {
    refuse_output_over_input(o.output, {o.input});
    if (o.model != "bricked" && o.model != "global") throw InvalidArgument("--model " + o.model + " is neither bricked nor global");
    if (o.brick && o.brick < 8) throw InvalidArgument("--brick " + std::to_string(o.brick) + " is below 8");
    if (o.threads) {
        set_default_thread_count(o.threads);
        set_blas_threads(static_cast<int>(o.threads));
    }
    if (o.coded()) return run_compress_coded(o);
    if (o.factor_scale != 1 || o.deadzone != 0.1 || o.level_growth != 2)
        throw InvalidArgument("--factor-scale, --deadzone and --level-growth need --psnr, --rmse, --bpv or --step");
    if (o.model == "global") return run_compress_global(o);
    if (!o.lod_ranks.empty()) throw InvalidArgument("--lod-ranks is for --model global");
    auto source = open_input(o.input, o.in);
    refuse_huge_values(*source);
    BrickedBuildOptions options;
    options.border = 2;
    options.inner = (o.brick ? o.brick : 32) - 2 * options.border;
    options.rank = o.rank ? o.rank : 16;
    if (!o.quant.empty()) options.quantization = parse_quantization_scheme(o.quant);
    options.payload.lossless = o.zstd;
    options.hooi_iterations = o.iterations ? o.iterations : 1;
    const ContainerHeader header = container_header(source->info(), options);
    ContainerWriter writer(o.output, header);
    const Octree octree = header.octree();
    log_info(fmt::format("{} {} {} -> {}: {} levels, {} bricks of {}^3, rank {}, {}", o.input, dims_to_string(header.dims),
                         dtype_name(header.dtype), o.output, octree.level_count(), octree.total_bricks(), octree.brick_size(), options.rank,
                         options.quantization.name()));
    Progress progress("compressing", octree.total_bricks(), "bricks");
    std::uint64_t reported = 0;
    options.progress = [&](std::uint64_t done, std::uint64_t, std::uint64_t) {
        progress.advance(done - reported);
        reported = done;
    };
    Stopwatch watch;
    const BuildReport report = build_bricked(*source, writer, options);
    Stopwatch write_watch;
    writer.finish();
    progress.finish();
    const double write_s = write_watch.seconds();
    const double total = watch.seconds();
    std::printf("tamr compress: %s -> %s\n", o.input.c_str(), o.output.c_str());
    print_levels(octree, report);
    print_summary(o, header, report, total);
    std::printf("  read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds), finish %.2f s\n",
                report.times.get("read"), report.times.get("decompose"), report.times.get("encode"),
                report.times.get("reconstruct"), write_s);
}

}  // namespace

void add_compress_command(CLI::App& app) {
    auto o = std::make_shared<CompressOptions>();
    CLI::App* cmd = app.add_subcommand("compress", "Compress a volume into a multiresolution .tamr container");
    cmd->add_option("input", o->input, "Volume file (any supported format)")->required();
    add_input_options(*cmd, o->in);
    cmd->add_option("-o,--output", o->output, "Output .tamr file")->required();
    cmd->add_option("--model", o->model,
                    "bricked (model 1: a Tucker model per brick, Sec. 4.2) or global (model 2: global mipmapped bases, "
                    "a core per brick, Sec. 4.3)")
        ->capture_default_str();
    cmd->add_option("--brick", o->brick,
                    "bricked: stored brick edge, inner + 2 x 2 border (default 32); global: inner brick edge B (default 64)")
        ->check(CLI::Range(8, 4096));
    cmd->add_option("--rank", o->rank, "Rank per mode of every brick (default 16 bricked, 32 global)")->check(CLI::Range(1, 4096));
    cmd->add_option("--border", o->border,
                    "global: voxels of neighbour overlap on each side (2 for gradients + 4 of context; 2 in the "
                    "rate–distortion mode)")
        ->check(CLI::Range(0, 64))
        ->each([o](const std::string&) { o->border_given = true; })
        ->capture_default_str();
    cmd->add_option("--lod-ranks", o->lod_ranks, "global: ranks whose RMSE every brick records (default 8,10,12,16,24,32)");
    cmd->add_option("--block-order", o->block_order,
                    "global: order of the row-block bases, weighted (by the global mode energies) or plain (Alg. 9)")
        ->capture_default_str();
    cmd->add_option("--seed", o->seed, "global: seed of the random HOOI start")->capture_default_str();
    cmd->add_option("--init", o->init,
                    "global: HOOI start, random (the thesis) or hosvd (one more pass: modes 1 and 2 from their Gram "
                    "matrices)")
        ->capture_default_str();
    cmd->add_option("--psnr", o->psnr,
                    "Rate–distortion mode: the smallest file whose level 0 has this PSNR in dB (lands in [P, P+1]); "
                    "ranks per brick and mode follow, coefficients entropy coded");
    cmd->add_option("--rmse", o->rmse, "Rate–distortion mode: level-0 RMSE at most this, in the input's units");
    cmd->add_option("--bpv", o->bits_per_voxel,
                    "Rate–distortion mode: the best PSNR in at most this many bits per voxel (8 x file bytes / voxels)");
    cmd->add_option("--step", o->step, "Rate–distortion mode at one given core quantization step (the input's units)");
    cmd->add_option("--max-trials", o->max_trials, "Rate–distortion mode: builds tried to meet a target")
        ->check(CLI::Range(1, 20))
        ->capture_default_str();
    cmd->add_option("--factor-scale", o->factor_scale, "Rate–distortion tuning: factor column step = this x step / slice norm")
        ->check(CLI::Range(0.01, 100.0))
        ->capture_default_str();
    cmd->add_option("--level-growth", o->level_growth, "Rate–distortion tuning: level L is quantized at step x this^L")
        ->check(CLI::Range(1.0, 16.0))
        ->capture_default_str();
    cmd->add_option("--deadzone", o->deadzone, "Rate–distortion tuning: core codes round |x|/step - this")
        ->check(CLI::Range(0.0, 0.49))
        ->capture_default_str();
    cmd->add_option("--quant", o->quant, "Quantization, e.g. \"U:16lin B:8log+\" (default U:16lin B:8logs+)");
    cmd->add_flag("--zstd", o->zstd, "Add the lossless zstd stage to every payload");
    cmd->add_option("--threads", o->threads, "Worker threads (default: all cores)")->check(CLI::Range(1, 1024));
    cmd->add_option("--iterations", o->iterations,
                    "bricked: HOOI sweeps per brick after the HOSVD init (default 1); global: HOOI passes over the "
                    "volume from a random start (default 2)")
        ->check(CLI::Range(1, 50));
    cmd->callback([o] { run_compress(*o); });
}

}  // namespace tamr::cli
