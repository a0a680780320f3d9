// tamr compress: a volume into a .tamr multiresolution container (model 1: bricked TA octree).

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <thread>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr::cli {

namespace {

struct CompressOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::string model = "bricked";
    std::size_t brick = 32;
    std::size_t rank = 16;
    std::string quant;
    bool zstd = false;
    std::size_t threads = 0;
    std::size_t iterations = 1;
};

void run_compress(const CompressOptions& o) {
    if (o.model != "bricked") throw InvalidArgument("--model " + o.model + " is not available yet (bricked)");
    if (o.brick < 8) throw InvalidArgument("--brick " + std::to_string(o.brick) + " is below 8");
    if (o.threads) {
        set_default_thread_count(o.threads);
        set_blas_threads(static_cast<int>(o.threads));
    }
    auto source = open_input(o.input, o.in);
    BrickedBuildOptions options;
    options.border = 2;
    options.inner = o.brick - 2 * options.border;
    options.rank = o.rank;
    if (!o.quant.empty()) options.quantization = parse_quantization_scheme(o.quant);
    options.payload.lossless = o.zstd;
    options.hooi_iterations = o.iterations;
    ContainerHeader header;
    header.model = ModelType::bricked;
    header.dtype = source->info().dtype;
    header.dims = source->dims();
    header.spacing = source->info().spacing;
    header.inner = static_cast<std::uint32_t>(options.inner);
    header.border = static_cast<std::uint32_t>(options.border);
    header.rank = static_cast<std::uint32_t>(o.rank);
    header.quantization = options.quantization;
    ContainerWriter writer(o.output, header);
    const Octree octree = header.octree();
    log_info(fmt::format("{} {} {} -> {}: {} levels, {} bricks of {}^3, rank {}, {}", o.input, dims_to_string(header.dims),
                         dtype_name(header.dtype), o.output, octree.level_count(), octree.total_bricks(), o.brick, o.rank,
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
    const double file_bytes = double(std::filesystem::file_size(o.output));
    const double voxels = double(report.source_voxels);
    const double source_bytes = voxels * double(dtype_size(header.dtype));
    std::printf("tamr compress: %s -> %s\n", o.input.c_str(), o.output.c_str());
    std::printf("  level  dims            bricks  constant\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        std::printf("  %-5zu  %-14s  %6llu  %8llu\n", l, dims_to_string(octree.level_dims(l)).c_str(),
                    static_cast<unsigned long long>(report.bricks_per_level[l]),
                    static_cast<unsigned long long>(report.constant_per_level[l]));
    std::printf("  file %.2f MB, %.4f bytes per voxel, ratio %.1f:1 against the %s source\n", file_bytes / 1e6,
                file_bytes / voxels, source_bytes / file_bytes, std::string(dtype_name(header.dtype)).c_str());
    std::printf("  %.2f s, %.1f MB/s of input; read %.2f s, decompose %.2f, encode %.2f, reconstruct %.2f (thread seconds), "
                "finish %.2f s\n",
                total, source_bytes / 1e6 / total, report.times.get("read"), report.times.get("decompose"),
                report.times.get("encode"), report.times.get("reconstruct"), write_s);
}

}  // namespace

void add_compress_command(CLI::App& app) {
    auto o = std::make_shared<CompressOptions>();
    CLI::App* cmd = app.add_subcommand("compress", "Compress a volume into a multiresolution .tamr container");
    cmd->add_option("input", o->input, "Volume file (any supported format)")->required();
    add_input_options(*cmd, o->in);
    cmd->add_option("-o,--output", o->output, "Output .tamr file")->required();
    cmd->add_option("--model", o->model, "bricked (model 1: a Tucker model per brick, Sec. 4.2)")->capture_default_str();
    cmd->add_option("--brick", o->brick, "Stored brick edge (inner + 2 x 2 border)")->capture_default_str();
    cmd->add_option("--rank", o->rank, "Rank per mode of every brick")->capture_default_str();
    cmd->add_option("--quant", o->quant, "Quantization, e.g. \"U:16lin B:8log+\" (default U:16lin B:8logs+)");
    cmd->add_flag("--zstd", o->zstd, "Add the lossless zstd stage to every payload");
    cmd->add_option("--threads", o->threads, "Worker threads (default: all cores)");
    cmd->add_option("--iterations", o->iterations, "HOOI sweeps per brick after the HOSVD init")->check(CLI::Range(1, 50))->capture_default_str();
    cmd->callback([o] { run_compress(*o); });
}

}  // namespace tamr::cli
