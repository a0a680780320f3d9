// tamr compress: a volume into a .tamr multiresolution container (model 1: bricked TA octree;
// model 2: global mipmapped TA bases with per-brick cores). The work is the library's
// (tamr/api/compress.hpp); this file parses options and prints what was built.

#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <numeric>
#include <thread>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/api/compress.hpp"
#include "tamr/core/communicator.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/tensor/blas_kernel.hpp"

namespace tamr::cli {

namespace {

struct CompressArguments {
    std::string input;
    InputOptions in;
    std::string output;
    std::string model = "bricked";
    std::string lod_ranks;
    std::string block_order = "weighted";
    std::string init = "random";
    std::size_t border = 6;
    std::string memory = "auto";
    CompressOptions options;
};

// One progress bar per phase of the library's build.
class ProgressDisplay {
public:
    void operator()(const CompressProgress& p) {
        if (!bar_ || p.phase != phase_) {
            if (bar_) bar_->finish();
            bar_ = std::make_unique<Progress>(p.phase, p.total, p.unit);
            phase_ = p.phase;
            reported_ = 0;
        }
        if (p.done > reported_) bar_->advance(p.done - reported_);
        reported_ = std::max(reported_, p.done);
    }
    void finish() {
        if (bar_) bar_->finish();
    }

private:
    std::unique_ptr<Progress> bar_;
    std::string phase_;
    std::uint64_t reported_ = 0;
};

void print_levels(const Octree& octree, const BuildReport& report) {
    std::printf("  level  dims            bricks  constant\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        std::printf("  %-5zu  %-14s  %6llu  %8llu\n", l, dims_to_string(octree.level_dims(l)).c_str(),
                    static_cast<unsigned long long>(report.bricks_per_level[l]),
                    static_cast<unsigned long long>(report.constant_per_level[l]));
}

void print_summary(const CompressReport& r) {
    const double file_bytes = double(r.file_bytes);
    const double voxels = double(r.build.source_voxels);
    const double source_bytes = voxels * double(dtype_size(r.header.dtype));
    std::printf("  file %.2f MB, %.4f bytes per voxel, ratio %.1f:1 against the %s source\n", file_bytes / 1e6,
                file_bytes / voxels, source_bytes / file_bytes, std::string(dtype_name(r.header.dtype)).c_str());
    std::printf("  %.2f s, %.1f MB/s of input\n", r.seconds, source_bytes / 1e6 / r.seconds);
}

// Half the physical memory, shared by the ranks this node runs (OpenMPI and Slurm say how many).
std::size_t default_memory_budget() {
    const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
    if (pages <= 0 || page <= 0) return 0;
    std::size_t local = 1;
    for (const char* name : {"OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE", "MPI_LOCALNRANKS"})
        if (const char* v = std::getenv(name)) {
            local = std::max<std::size_t>(1, std::strtoul(v, nullptr, 10));
            break;
        }
    return std::size_t(pages) * std::size_t(page) / 2 / local;
}

void print_global_phases(const BuildReport& b) {
    std::printf("  phases: hooi %.2f s, bases %.2f s, read %.2f s, global core %.2f s; cores %.2f, encode %.2f, lod %.2f "
                "(thread seconds)\n",
                b.times.get("hooi"), b.times.get("bases"), b.times.get("read"), b.times.get("global core"), b.times.get("cores"),
                b.times.get("encode"), b.times.get("lod"));
}

// A distributed build: every rank's phase times, one line each, on rank 0.
void print_rank_times(Communicator& comm, const BuildReport& build, bool global) {
    // Model 1: read, decompose, encode, reconstruct; model 2: its HOOI passes, read, the
    // exchanges of slices and LOD sums, cores, encode, LOD errors.
    const std::vector<const char*> phases =
        global ? std::vector<const char*>{"hooi", "read", "exchange", "lod reduce", "cores", "encode", "lod", "finish", "total"}
               : std::vector<const char*>{"read", "decompose", "encode", "reconstruct", "finish", "total"};
    std::vector<double> mine;
    for (const char* p : phases) mine.push_back(build.times.get(p));
    rusage usage{};
    ::getrusage(RUSAGE_SELF, &usage);
    mine.push_back(double(usage.ru_maxrss) / 1024);  // MiB (ru_maxrss is in KiB on Linux)
    const auto all = comm.gather({reinterpret_cast<const unsigned char*>(mine.data()), mine.size() * sizeof(double)}, 0);
    for (std::size_t r = 0; r < all.size(); ++r) {
        std::vector<double> t(mine.size());
        std::memcpy(t.data(), all[r].data(), std::min(all[r].size(), t.size() * sizeof(double)));
        if (global)
            std::printf("  rank %zu: hooi %.2f s, read %.2f s, exchange %.2f s, lod sums %.2f s; cores %.2f, encode %.2f, lod %.2f "
                        "(thread seconds); finish %.2f s, total %.2f s, peak memory %.0f MiB\n",
                        r, t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7], t[8], t[9]);
        else
            std::printf("  rank %zu: read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds), finish %.2f s, "
                        "total %.2f s, peak memory %.0f MiB\n", r, t[0], t[1], t[2], t[3], t[4], t[5], t[6]);
    }
}

void run_compress(CompressArguments& a) {
    refuse_output_over_input(a.output, {a.input});
    CompressOptions& o = a.options;
    if (a.model != "bricked" && a.model != "global") throw InvalidArgument("--model " + a.model + " is neither bricked nor global");
    o.model = a.model == "global" ? ModelType::global : ModelType::bricked;
    if (a.init != "random" && a.init != "hosvd") throw InvalidArgument("--init " + a.init + " is neither random nor hosvd");
    o.hosvd_init = a.init == "hosvd";
    if (a.block_order != "weighted" && a.block_order != "plain")
        throw InvalidArgument("--block-order " + a.block_order + " is neither weighted nor plain");
    o.weighted_blocks = a.block_order == "weighted";
    o.border = a.border;
    o.lod_ranks.clear();
    if (!a.lod_ranks.empty())
        for (const std::size_t v : parse_size_list(a.lod_ranks, "--lod-ranks")) o.lod_ranks.push_back(static_cast<std::uint32_t>(v));
    o.communicator = launch_communicator();
    // Without --threads, all cores as far as their threads fit an address-space limit (each maps
    // about kThreadAddressSpace; compress refuses an explicit --threads beyond that).
    if (!o.threads) {
        const std::size_t cores = std::max(1u, std::thread::hardware_concurrency()), fit = threads_within_address_space();
        if (fit < cores && fit > 0) {
            o.threads = fit;
            log_info(fmt::format("{} of the {} cores' threads fit the address-space limit ({} MiB, `ulimit -v`): compressing on {}",
                                 fit, cores, address_space_limit() >> 20, fit));
        }
    }
    o.memory = a.memory == "auto" ? default_memory_budget() : a.memory == "none" ? 0 : parse_bytes(a.memory, "--memory");
    ProgressDisplay display;
    o.progress = [&](const CompressProgress& p) { display(p); };
    const bool follower = o.communicator && o.communicator->rank() > 0;
    o.message = [follower](const std::string& text) {
        if (follower) return;
        if (text.rfind("warning: ", 0) == 0) std::fprintf(stderr, "tamr: %s\n", text.c_str());
        else log_info(text);
    };
    const CompressReport r = compress([&] { return open_input(a.input, a.in); }, a.output, o);
    display.finish();
    const Octree octree = r.header.octree();
    if (o.coded()) {
        std::printf("tamr compress: %s -> %s (model %d, coded: step %.5g%s%s)\n", a.input.c_str(), a.output.c_str(),
                    o.model == ModelType::global ? 2 : 1, r.trials[r.kept].step,
                    std::isnan(r.max_error) ? "" : fmt::format(", max error {:g}", r.max_error).c_str(),
                    r.target.empty() ? "" : (", target " + r.target).c_str());
        print_levels(octree, r.build);
        const std::uint64_t constant = std::accumulate(r.build.constant_per_level.begin(), r.build.constant_per_level.end(), std::uint64_t{0});
        const double coded_bricks = std::max(1.0, double(octree.total_bricks() - constant));
        std::printf("  level 0: PSNR %.2f dB, rmse %.5g (as extracted, full rank); %.4f bits/voxel; mean max-rank %.1f over coded bricks\n",
                    r.level0_psnr, r.level0_rmse, r.trials[r.kept].bits_per_voxel, double(r.build.rank_sum) / coded_bricks);
        if (r.trials.size() > 1 || !r.probes.empty() || !r.sample_trials.empty())
            std::printf("  %zu trial builds%s%s, %.2f s in all\n", r.trials.size(),
                        r.probes.empty() ? "" : fmt::format(" and {} brick probes", r.probes.size()).c_str(),
                        r.sample_trials.empty() ? ""
                                                : fmt::format(" after {} on a sample (1 in {} of the {}-slice slabs)", r.sample_trials.size(),
                                                              r.sample_stride, kTrialSampleSlab).c_str(),
                        r.total_seconds);
        print_summary(r);
        if (o.model == ModelType::global)
            print_global_phases(r.build);
        else
            std::printf("  read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds)\n", r.build.times.get("read"),
                        r.build.times.get("decompose"), r.build.times.get("encode"), r.build.times.get("reconstruct"));
    } else if (o.model == ModelType::global) {
        std::printf("tamr compress: %s -> %s (model 2, global bases)\n", a.input.c_str(), a.output.c_str());
        print_levels(octree, r.build);
        std::printf("  global HOOI fit per pass:");
        for (const double f : r.build.fits) std::printf(" %.5f", f);
        std::printf(" (the last: the final bases)\n");
        print_summary(r);
        print_global_phases(r.build);
    } else {
        std::printf("tamr compress: %s -> %s\n", a.input.c_str(), a.output.c_str());
        print_levels(octree, r.build);
        print_summary(r);
        std::printf("  read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds), finish %.2f s\n",
                    r.build.times.get("read"), r.build.times.get("decompose"), r.build.times.get("encode"),
                    r.build.times.get("reconstruct"), r.build.times.get("finish"));
    }
    if (o.communicator && o.communicator->size() > 1) print_rank_times(*o.communicator, r.build, o.model == ModelType::global);
}

}  // namespace

void add_compress_command(CLI::App& app) {
    auto a = std::make_shared<CompressArguments>();
    CompressOptions* o = &a->options;
    CLI::App* cmd = app.add_subcommand("compress",
                                       "Compress a volume into a multiresolution .tamr container (model 1 also under "
                                       "mpirun -np N: N processes write one container, docs/cluster.md)");
    cmd->add_option("input", a->input, "Volume file (any supported format)")->required();
    add_input_options(*cmd, a->in);
    cmd->add_option("-o,--output", a->output, "Output .tamr file")->required();
    cmd->add_option("--model", a->model,
                    "bricked (model 1: a Tucker model per brick, Sec. 4.2) or global (model 2: global mipmapped bases, "
                    "a core per brick, Sec. 4.3)")
        ->capture_default_str();
    cmd->add_option("--brick", o->brick,
                    "bricked: stored brick edge, inner + 2 x 2 border (default 32; 44 with --step; with --psnr, --rmse or --bpv "
                    "44, 64 or 32, whichever trades bits for error best at the first trial's step, and the error-bounded "
                    "trials' own choice of the three, the smallest file at their first bound's step; with --max-error alone "
                    "the smallest file's of the three at the step walk's best step); "
                    "global: inner brick edge B (default 64; 24 with --step; with --psnr, --rmse, --bpv or --max-error 24, 64 "
                    "or 32, as for bricked)")
        ->check(CLI::Range(8, 4096));
    cmd->add_option("--rank", o->rank, "Rank per mode of every brick (default 16 bricked, 32 global)")->check(CLI::Range(1, 4096));
    cmd->add_option("--border", a->border,
                    "global: voxels of neighbour overlap on each side (2 for gradients + 4 of context; 2 in the "
                    "rate–distortion mode)")
        ->check(CLI::Range(0, 64))
        ->each([o](const std::string&) { o->border_given = true; })
        ->capture_default_str();
    cmd->add_option("--lod-ranks", a->lod_ranks, "global: ranks whose RMSE every brick records (default 8,10,12,16,24,32)");
    cmd->add_option("--block-order", a->block_order,
                    "global: order of the row-block bases, weighted (by the global mode energies) or plain (Alg. 9)")
        ->capture_default_str();
    cmd->add_option("--seed", o->seed, "global: seed of the random HOOI start")->capture_default_str();
    cmd->add_option("--init", a->init,
                    "global: HOOI start, random (the thesis) or hosvd (one more pass: modes 1 and 2 from their Gram "
                    "matrices)")
        ->capture_default_str();
    cmd->add_option("--psnr", o->psnr,
                    "Rate–distortion mode: the smallest file whose level 0 has this PSNR in dB (lands in [P, P+1], or above "
                    "it where an error-bounded file is smaller: integer volumes, an RMSE of at most 3 units); ranks per "
                    "brick and mode follow, coefficients entropy coded");
    cmd->add_option("--rmse", o->rmse,
                    "Rate–distortion mode: level-0 RMSE at most this, in the input's units (in [E/1.122, E], or below where an "
                    "error-bounded file is smaller, as --psnr)");
    cmd->add_option("--bpv", o->bits_per_voxel,
                    "Rate–distortion mode: the best PSNR in at most this many bits per voxel (8 x file bytes / voxels)");
    cmd->add_option("--step", o->step, "Rate–distortion mode at one given core quantization step (the input's units)");
    cmd->add_option("--max-error", o->max_error,
                    "Error-bounded mode: every level-0 voxel within this many sample units of the input, by a "
                    "residual per brick; integer volumes take it whole (rounded down), 0 is lossless; the Tucker step that makes "
                    "the smallest file is searched for unless --step gives it");
    cmd->add_flag("!--no-residual", o->try_error_bounded,
                  "Rate–distortion mode: --psnr, --rmse and --bpv build plain files only, not the error-bounded family "
                  "(every level-0 brick keeps its Tucker part: rank truncation and GPU reconstruction reach it all)");
    cmd->add_option("--max-trials", o->max_trials,
                    "Rate–distortion mode: builds tried to meet a target, or to find --max-error's step (2 brick-probe builds "
                    "come on top without --brick; a target's error-bounded trials on integer volumes too: at most 13 + "
                    "log2 of the bound)")
        ->check(CLI::Range(1, 20))
        ->capture_default_str();
    cmd->add_option("--trial-sample", o->trial_sample,
                    "Rate–distortion mode: a target's brick probe, step search and error-bounded trials first build 1 in this "
                    "many 64-slice slabs, then the whole volume from the step and bound they point to (0: chosen from the "
                    "volume: 1 in 2 to 1 in 8 from 2^26 voxels and 449 slices, 8 slabs, on, else none; 1: every trial whole)")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    cmd->add_option("--factor-scale", o->factor_scale, "Rate–distortion tuning: factor column step = this x step / slice norm")
        ->check(CLI::Range(0.01, 100.0))
        ->capture_default_str();
    cmd->add_option("--level-growth", o->level_growth, "Rate–distortion tuning: level L is quantized at step x this^L (with --max-error, levels 1 and coarser at "
                    "most at a cap x this: 16 sample units on integer volumes, one residual step from a bound of 8 on; 16 "
                    "residual steps on float ones)")
        ->check(CLI::Range(1.0, 16.0))
        ->capture_default_str();
    cmd->add_option("--deadzone", o->deadzone, "Rate–distortion tuning: core codes round |x|/step - this")
        ->check(CLI::Range(0.0, 0.49))
        ->capture_default_str();
    cmd->add_option("--rdo", o->rdo,
                    "Rate–distortion tuning: core codes move toward zero where (error)^2 + this x (ln 2/6) step^2 x bits "
                    "is lower (0: rounding only)")
        ->check(CLI::Range(0.0, 10.0))
        ->capture_default_str();
    cmd->add_option("--quant", o->quant, "Quantization, e.g. \"U:16lin B:8log+\" (default U:16lin B:8logs+)");
    cmd->add_flag("--zstd", o->zstd, "Add the lossless zstd stage to every payload");
    cmd->add_option("--memory", a->memory,
                    "Bytes of slice windows per process, e.g. 4GiB; a wider volume is built in tiles (model 1: the same "
                    "container; model 2: within round-off of it) (auto: half the physical memory, shared by the ranks of "
                    "one node; none: no bound)")
        ->capture_default_str();
    cmd->add_option("--threads", o->threads, "Worker threads (default: all cores; under mpirun, per rank)")->check(CLI::Range(1, 1024));
    cmd->add_option("--iterations", o->iterations,
                    "bricked: HOOI sweeps per brick after the HOSVD init (default 1); global: HOOI passes over the "
                    "volume from a random start (default 2)")
        ->check(CLI::Range(1, 50));
    cmd->callback([a] { run_compress(*a); });
}

}  // namespace tamr::cli
