// tamr bench decode: whole-level and brick reconstruction speed on this machine, the latter
// against the GEMM rate of the same shapes measured in the same run; tamr bench level: the
// whole-level figure for a user's container.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/decode/brick_decoder.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/eval/zfp_codec.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr::cli {

namespace {

struct BenchOptions {
    std::size_t brick = 64;
    std::size_t rank = 32;
    std::size_t k = 32;
    std::size_t threads = 0;
    std::string backend = "cpu";
    std::string model = "bricked";
    std::string output = "f32";
    bool zfp = zfp_supported();
    double seconds = 2.0;
    bool json = false;
};

// Runs `work(thread)` on every pool thread (single-threaded BLAS) until `seconds` passed;
// returns (iterations, seconds).
std::pair<std::uint64_t, double> run_for(double seconds, const std::function<void(std::size_t)>& work) {
    ThreadPool& pool = default_thread_pool();
    std::atomic<std::uint64_t> count{0};
    Stopwatch watch;
    ScopedBlasThreads single(1);
    pool.parallel_for(pool.size(), [&](std::size_t t) {
        while (watch.seconds() < seconds) {
            work(t);
            ++count;
        }
    });
    return {count.load(), watch.seconds()};
}

// Whole-level decode as a user meets it: level 0 of a container into one full volume
// (extract_region: entropy decoding, reconstruction, the inner parts placed) at `rank` (0: all),
// only the volume's own voxels counted; ZFP decompresses the same volume at no lower PSNR (its
// fixed-accuracy mode, the tolerance bisected), both on every thread.
struct LevelFigures {
    double tamr_rate = 0, tamr_bits = 0, tamr_psnr = 0;
    double zfp_rate = 0, zfp_bits = 0, zfp_psnr = 0;
};

LevelFigures measure_level(const ContainerReader& reader, const Tensor<float>& original, std::size_t rank, double seconds, bool zfp) {
    LevelFigures f;
    const double voxels = double(original.numel());
    const ExtractRequest request{0, rank, {}};
    Tensor<float> level0 = extract_region(reader, request);
    f.tamr_psnr = compare(original.view(), level0.view()).psnr_db();
    std::size_t runs = 0;
    Stopwatch watch;
    while (watch.seconds() < seconds || runs == 0) {
        level0 = extract_region(reader, request);
        ++runs;
    }
    f.tamr_rate = voxels * double(runs) / watch.seconds();
    f.tamr_bits = 8.0 * double(reader.file_size()) / voxels;
    if (zfp) {
        const ZfpVolume z = zfp_at_psnr(original.view(), f.tamr_psnr);
        Tensor<float> back(original.shape(), uninitialized);
        zfp_decompress(z, back.data());
        f.zfp_psnr = compare(original.view(), back.view()).psnr_db();
        f.zfp_bits = z.bits_per_voxel();
        std::size_t zruns = 0;
        Stopwatch zwatch;
        while (zwatch.seconds() < seconds || zruns == 0) {
            zfp_decompress(z, back.data());
            ++zruns;
        }
        f.zfp_rate = voxels * double(zruns) / zwatch.seconds();
    }
    return f;
}

nlohmann::json level_json(const LevelFigures& f, bool zfp) {
    nlohmann::json j;
    j["tamr"] = {{"bits_per_voxel", f.tamr_bits}, {"psnr_db", f.tamr_psnr}, {"voxels_per_second", f.tamr_rate}};
    // A lossless tamr file (PSNR inf, written as null) is compared with ZFP's reversible mode.
    if (zfp)
        j["zfp_accuracy"] = {{"bits_per_voxel", f.zfp_bits}, {"psnr_db", f.zfp_psnr}, {"voxels_per_second", f.zfp_rate},
                             {"mode", std::isinf(f.tamr_psnr) ? "reversible" : "accuracy"}};
    return j;
}

void run_bench_decode(const BenchOptions& o) {
    if (o.backend != "cpu") throw InvalidArgument("--backend " + o.backend + " was not built into this tamr (cpu only)");
    if (o.threads) {
        set_default_thread_count(o.threads);
        set_blas_threads(static_cast<int>(o.threads));
    }
    if (o.brick < 8 || o.rank < 1 || o.rank > o.brick) throw InvalidArgument("need 8 <= --brick and 1 <= --rank <= --brick");
    if (o.k < 1 || o.k > o.rank) throw InvalidArgument("--k must be in [1, --rank]");
    if (o.model != "bricked" && o.model != "global") throw InvalidArgument("--model " + o.model + " is neither bricked nor global");
    if (o.output != "f32" && o.output != "u16") throw InvalidArgument("--output " + o.output + " is neither f32 nor u16");
    const bool global = o.model == "global";
    if (global && o.brick < 2 * 6 + 8) throw InvalidArgument("--model global needs --brick >= 20 (64 inner + 2 x 6 border at 76)");
    // Realistic bricks: a generated dental volume compressed into a container.
    const TemporaryDirectory scratch("tamr_bench_");
    const std::filesystem::path& dir = scratch.path();
    const std::size_t edge = std::max<std::size_t>(2 * o.brick, 160);
    auto source = open_volume(fmt::format("synthetic:dental:{},{},{}", edge, edge, edge));
    log_info(fmt::format("building a model-{} container of {}^3 bricks at rank {} from {}", global ? 2 : 1, o.brick, o.rank,
                         source->name()));
    if (global) {
        GlobalBuildOptions build;
        build.border = 6;
        build.inner = o.brick - 2 * build.border;
        build.rank = o.rank;
        build.lod_ranks = {static_cast<std::uint32_t>(o.rank)};
        ContainerWriter writer(dir / "bench.tamr", container_header(source->info(), build));
        build_global(*source, writer, build);
        writer.finish();
    } else {
        BrickedBuildOptions build;
        build.inner = o.brick - 4;
        build.rank = o.rank;
        ContainerWriter writer(dir / "bench.tamr", container_header(source->info(), build));
        build_bricked(*source, writer, build);
        writer.finish();
    }
    const auto reader = ContainerReader::open(dir / "bench.tamr");
    struct Job {
        std::span<const unsigned char> payload;
        std::array<TensorView<const float>, 3> factors;  // model 2: the brick's bases
    };
    std::vector<Job> jobs;
    for (std::uint64_t id = 0; id < reader->octree().brick_count(0); ++id) {
        if (reader->entry(id).is_constant()) continue;
        Job job{reader->payload(id), {}};
        if (global) {
            const BrickId b = reader->octree().brick(id);
            for (std::size_t n = 0; n < 3; ++n) job.factors[n] = reader->global_bases()->decode_factor(0, n, b.position[n]).view();
        }
        jobs.push_back(job);
    }
    if (jobs.empty()) throw Error("bench decode: the generated container has no non-constant bricks");

    const std::size_t s = o.brick, k = o.k;
    const std::size_t threads = default_thread_pool().size();
    const bool u16 = o.output == "u16";
    const double lo = reader->header().range.min, hi = reader->header().range.max;
    const float u16_scale = hi > lo ? float(65535.0 / (hi - lo)) : 0.f;
    std::vector<BrickDecoder> decoders(threads);
    std::vector<std::vector<float>> outputs(threads, std::vector<float>(s * s * s));
    std::vector<std::vector<std::uint16_t>> outputs16(threads, std::vector<std::uint16_t>(u16 ? s * s * s : 0));
    std::vector<std::size_t> next(threads, 0);
    log_info(fmt::format("decoding {} bricks at K = {} to {} on {} threads for {:.0f} s", jobs.size(), k, o.output, threads, o.seconds));
    const auto [bricks, seconds] = run_for(o.seconds, [&](std::size_t t) {
        const Job& job = jobs[(next[t]++ * threads + t) % jobs.size()];
        const BrickPayload payload = BrickPayload::parse(job.payload);
        float* out = outputs[t].data();
        if (u16) {
            // 16-bit output over the volume's range, as a renderer's texture would hold it.
            // The payload alone (no floor): the products' and the conversion's speed.
            if (global) decoders[t].decode_u16(payload, k, job.factors, float(lo), u16_scale, outputs16[t].data(), {});
            else decoders[t].decode_u16(payload, k, float(lo), u16_scale, outputs16[t].data(), {});
        } else if (global) {
            decoders[t].decode(payload, k, job.factors, out);
        } else {
            decoders[t].decode(payload, k, out);
        }
    });
    // The same three GEMM shapes, float inputs already there: the bound of this decoder.
    std::vector<std::array<Tensor<float>, 6>> shapes(threads);
    for (auto& g : shapes) {
        g[0] = Tensor<float>(Shape{s, k}), g[1] = Tensor<float>(Shape{k, k * k});
        g[2] = Tensor<float>(Shape{s, s * k});
        g[3] = Tensor<float>(Shape{s * s, k}), g[4] = Tensor<float>(Shape{s * s, s});
        g[5] = Tensor<float>(Shape{s, k * k});
        for (auto& m : g) m.fill(0.5f);
    }
    const auto [gemm_runs, gemm_seconds] = run_for(o.seconds / 2, [&](std::size_t t) {
        auto& g = shapes[t];
        gemm<float>(Op::none, Op::none, 1.f, g[0].view(), g[1].view(), 0.f, g[5].view());        // S x K^2
        for (std::size_t z = 0; z < k; ++z)                                                        // per slice
            gemm<float>(Op::none, Op::transpose, 1.f, TensorView<const float>(g[5].data() + z * s * k, Shape{s, k}),
                        g[0].view(), 0.f, TensorView<float>(g[2].data() + z * s * s, Shape{s, s}));
        gemm<float>(Op::none, Op::transpose, 1.f, TensorView<const float>(g[2].data(), Shape{s * s, k}), g[0].view(), 0.f,
                    g[4].view());                                                                  // S^2 x S
    });
    const double flops = BrickDecoder::flops(s, k);
    const double voxels_per_second = double(bricks) * double(s * s * s) / seconds;
    const double flops_per_voxel = flops / double(s * s * s);
    const double gemm_rate = double(gemm_runs) * flops / gemm_seconds;
    const double efficiency = voxels_per_second * flops_per_voxel / gemm_rate;
    // The same volume through ZFP at tamr's rate, decompressed whole on the same threads.
    const Tensor<float> volume = source->read_all();
    const double voxels = double(volume.numel());
    // The figure a user meets first: the whole level 0 of this container into one volume.
    const LevelFigures level = measure_level(*reader, volume, k, o.seconds / 2, o.zfp);
    const double tamr_bits = level.tamr_bits;
    double zfp_rate = 0, zfp_bits = 0, zfp_psnr = 0;
    if (o.zfp) {
        const ZfpVolume z = zfp_compress(volume.view(), {ZfpSettings::Mode::rate, tamr_bits});
        Tensor<float> back(volume.shape(), uninitialized);
        std::uint64_t runs = 0;
        Stopwatch watch;
        while (runs == 0 || watch.seconds() < o.seconds / 2) {
            zfp_decompress(z, back.data());
            ++runs;
        }
        zfp_rate = double(runs) * voxels / watch.seconds();
        zfp_bits = z.bits_per_voxel();
        zfp_psnr = compare(volume.view(), back.view()).psnr_db();
    }
    if (o.json) {
        nlohmann::json j;
        j["level"] = level_json(level, o.zfp);
        j["backend"] = o.backend;
        j["brick"] = s;
        j["rank"] = o.rank;
        j["k"] = k;
        j["threads"] = threads;
        j["bricks_decoded"] = bricks;
        j["voxels_per_second"] = voxels_per_second;
        j["flops_per_voxel"] = flops_per_voxel;
        j["gemm_flops_per_second"] = gemm_rate;
        j["efficiency"] = efficiency;
        j["model"] = o.model;
        j["output"] = o.output;
        j["bits_per_voxel"] = tamr_bits;
        j["psnr_db"] = level.tamr_psnr;
        if (o.zfp) {
            j["zfp_voxels_per_second"] = zfp_rate;
            j["zfp_bits_per_voxel"] = zfp_bits;
            j["zfp_psnr_db"] = zfp_psnr;
        }
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("decode level 0 (%zu^3) into one volume at K = %zu, %zu threads: %.1f Mvoxel/s of the volume's voxels, "
                "%.3f bits/voxel, %.2f dB\n", edge, k, threads, level.tamr_rate / 1e6, level.tamr_bits, level.tamr_psnr);
    if (o.zfp)
        std::printf("  zfp fixed accuracy at no lower PSNR: %.1f Mvoxel/s, %.3f bits/voxel, %.2f dB (tamr %.2fx its speed)\n",
                    level.zfp_rate / 1e6, level.zfp_bits, level.zfp_psnr, level.tamr_rate / level.zfp_rate);
    std::printf("decode %zu^3 model-%d bricks at K = %zu to %s (stored rank %zu, %s), %zu threads:\n", s, global ? 2 : 1, k,
                o.output.c_str(), o.rank, reader->header().quantization.name().c_str(), threads);
    std::printf("  %.1f Mvoxel/s (%.0f bricks/s), %.1f FLOP/voxel, %.1f GFLOP/s useful\n", voxels_per_second / 1e6,
                double(bricks) / seconds, flops_per_voxel, voxels_per_second * flops_per_voxel / 1e9);
    std::printf("  GEMMs of the same shapes: %.1f GFLOP/s -> efficiency %.2f\n", gemm_rate / 1e9, efficiency);
    std::printf("  the volume (%zu^3): tamr %.3f bits/voxel, %.2f dB at K = %zu\n", edge, tamr_bits, level.tamr_psnr, k);
    if (o.zfp)
        std::printf("  zfp at the same rate: %.3f bits/voxel, %.2f dB, decompressed at %.1f Mvoxel/s (%.1fx slower)\n", zfp_bits,
                    zfp_psnr, zfp_rate / 1e6, voxels_per_second / zfp_rate);
}

struct LevelBenchOptions {
    std::string container, original;
    InputOptions in;
    double seconds = 3;
    bool zfp = zfp_supported();
    bool json = false;
};

// tamr bench level: measure_level on a user's container and the volume it was built from.
void run_bench_level(const LevelBenchOptions& o) {
    const auto reader = ContainerReader::open(o.container);
    auto source = open_input(o.original, o.in);
    if (source->dims() != reader->header().dims) throw InvalidArgument("bench level: the original's dims differ from the container's");
    const Tensor<float> original = source->read_all();
    const LevelFigures f = measure_level(*reader, original, 0, o.seconds, o.zfp);
    const std::size_t threads = default_thread_pool().size();
    if (o.json) {
        nlohmann::json j = level_json(f, o.zfp);
        j["container"] = o.container;
        j["quantization"] = reader->header().quantization.name();
        j["threads"] = threads;
        j["voxels"] = original.numel();
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("decode level 0 of %s (%s, %s) into one volume, %zu threads:\n", o.container.c_str(),
                dims_to_string(reader->header().dims).c_str(), reader->header().quantization.name().c_str(), threads);
    std::printf("  tamr: %.1f Mvoxel/s of the volume's voxels, %.3f bits/voxel, %.2f dB\n", f.tamr_rate / 1e6, f.tamr_bits,
                f.tamr_psnr);
    if (o.zfp)
        std::printf("  zfp %s: %.1f Mvoxel/s, %.3f bits/voxel, %.2f dB (tamr %.2fx its speed)\n",
                    std::isinf(f.tamr_psnr) ? "reversible (tamr is lossless)" : "fixed accuracy at no lower PSNR", f.zfp_rate / 1e6,
                    f.zfp_bits, f.zfp_psnr, f.tamr_rate / f.zfp_rate);
}

}  // namespace

void add_bench_command(CLI::App& app) {
    CLI::App* bench = app.add_subcommand("bench", "Benchmarks of this machine (decode)");
    bench->require_subcommand(1);
    auto o = std::make_shared<BenchOptions>();
    CLI::App* d = bench->add_subcommand("decode", "Brick reconstruction speed against the GEMM rate of the same shapes");
    d->add_option("--brick", o->brick, "Decoded brick edge (model 2: 12 of it are borders)")->check(CLI::Range(8, 1024))->capture_default_str();
    d->add_option("--rank", o->rank, "Stored rank per brick")->check(CLI::Range(1, 1024))->capture_default_str();
    d->add_option("--k", o->k, "Rank decoded at (<= --rank)")->check(CLI::Range(1, 1024))->capture_default_str();
    d->add_option("--threads", o->threads, "Threads (default: all cores)")->check(CLI::Range(1, 1024));
    d->add_option("--backend", o->backend, "cpu")->capture_default_str();
    d->add_option("--model", o->model, "bricked (model 1) or global (model 2: cores on shared bases)")->capture_default_str();
    d->add_option("--output", o->output, "f32, or u16 over the volume's range")->capture_default_str();
    d->add_flag("!--no-zfp", o->zfp, "Skip the ZFP comparison (skipped where tamr is built without ZFP)");
    d->add_option("--seconds", o->seconds, "Seconds to decode")->check(CLI::Range(0.1, 600.0))->capture_default_str();
    d->add_flag("--json", o->json, "One JSON object on stdout");
    d->callback([o] { run_bench_decode(*o); });
    auto l = std::make_shared<LevelBenchOptions>();
    CLI::App* level = bench->add_subcommand("level", "Whole-level decode of a container into one volume, against ZFP at the same PSNR");
    level->add_option("container", l->container, ".tamr container")->required();
    level->add_option("original", l->original, "The volume it was built from")->required();
    add_input_options(*level, l->in);
    level->add_option("--seconds", l->seconds, "Seconds to decode each")->check(CLI::Range(0.1, 600.0))->capture_default_str();
    level->add_flag("!--no-zfp", l->zfp, "Skip the ZFP comparison (skipped where tamr is built without ZFP)");
    level->add_flag("--json", l->json, "One JSON object on stdout");
    level->callback([l] { run_bench_level(*l); });
}

}  // namespace tamr::cli
