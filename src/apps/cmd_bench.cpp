// tamr bench decode: brick reconstruction speed on this machine, against the GEMM rate of the
// same shapes measured in the same run.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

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
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr::cli {

namespace {

struct BenchOptions {
    std::size_t brick = 64;
    std::size_t rank = 32;
    std::size_t k = 32;
    std::size_t threads = 0;
    std::string backend = "cpu";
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

void run_bench_decode(const BenchOptions& o) {
    if (o.backend != "cpu") throw InvalidArgument("--backend " + o.backend + " was not built into this tamr (cpu only)");
    if (o.threads) {
        set_default_thread_count(o.threads);
        set_blas_threads(static_cast<int>(o.threads));
    }
    if (o.brick < 8 || o.rank < 1 || o.rank > o.brick) throw InvalidArgument("need 8 <= --brick and 1 <= --rank <= --brick");
    if (o.k < 1 || o.k > o.rank) throw InvalidArgument("--k must be in [1, --rank]");
    // Realistic bricks: a generated dental volume compressed into a container.
    const TemporaryDirectory scratch("tamr_bench_");
    const std::filesystem::path& dir = scratch.path();
    const std::size_t edge = std::max<std::size_t>(2 * o.brick, 160);
    auto source = open_volume(fmt::format("synthetic:dental:{},{},{}", edge, edge, edge));
    BrickedBuildOptions build;
    build.inner = o.brick - 4;
    build.rank = o.rank;
    ContainerHeader header;
    header.dims = source->dims();
    header.inner = static_cast<std::uint32_t>(build.inner);
    header.rank = static_cast<std::uint32_t>(o.rank);
    header.quantization = build.quantization;
    log_info(fmt::format("building a container of {}^3 bricks at rank {} from {}", o.brick, o.rank, source->name()));
    {
        ContainerWriter writer(dir / "bench.tamr", header);
        build_bricked(*source, writer, build);
        writer.finish();
    }
    const auto reader = ContainerReader::open(dir / "bench.tamr");
    std::vector<std::span<const unsigned char>> payloads;
    for (std::uint64_t id = 0; id < reader->octree().brick_count(0); ++id)
        if (!reader->entry(id).is_constant()) payloads.push_back(reader->payload(id));
    if (payloads.empty()) throw Error("bench decode: the generated container has no non-constant bricks");

    const std::size_t s = o.brick, k = o.k;
    const std::size_t threads = default_thread_pool().size();
    std::vector<BrickDecoder> decoders(threads);
    std::vector<std::vector<float>> outputs(threads, std::vector<float>(s * s * s));
    std::vector<std::size_t> next(threads, 0);
    log_info(fmt::format("decoding {} bricks at K = {} on {} threads for {:.0f} s", payloads.size(), k, threads, o.seconds));
    const auto [bricks, seconds] = run_for(o.seconds, [&](std::size_t t) {
        const auto& p = payloads[(next[t]++ * threads + t) % payloads.size()];
        decoders[t].decode(BrickPayload::parse(p), k, outputs[t].data());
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
    if (o.json) {
        nlohmann::json j;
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
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("decode %zu^3 bricks at K = %zu (stored rank %zu, %s), %zu threads:\n", s, k, o.rank,
                build.quantization.name().c_str(), threads);
    std::printf("  %.1f Mvoxel/s (%.0f bricks/s), %.1f FLOP/voxel, %.1f GFLOP/s useful\n", voxels_per_second / 1e6,
                double(bricks) / seconds, flops_per_voxel, voxels_per_second * flops_per_voxel / 1e9);
    std::printf("  GEMMs of the same shapes: %.1f GFLOP/s -> efficiency %.2f\n", gemm_rate / 1e9, efficiency);
}

}  // namespace

void add_bench_command(CLI::App& app) {
    CLI::App* bench = app.add_subcommand("bench", "Benchmarks of this machine (decode)");
    bench->require_subcommand(1);
    auto o = std::make_shared<BenchOptions>();
    CLI::App* d = bench->add_subcommand("decode", "Brick reconstruction speed against the GEMM rate of the same shapes");
    d->add_option("--brick", o->brick, "Stored brick edge")->capture_default_str();
    d->add_option("--rank", o->rank, "Stored rank per brick")->capture_default_str();
    d->add_option("--k", o->k, "Rank decoded at (<= --rank)")->capture_default_str();
    d->add_option("--threads", o->threads, "Threads (default: all cores)");
    d->add_option("--backend", o->backend, "cpu")->capture_default_str();
    d->add_option("--seconds", o->seconds, "Seconds to decode")->check(CLI::Range(0.1, 600.0))->capture_default_str();
    d->add_flag("--json", o->json, "One JSON object on stdout");
    d->callback([o] { run_bench_decode(*o); });
}

}  // namespace tamr::cli
