// Brick payload decode cost: parse (validation, zstd when on) and dequantization of factors
// and core into float buffers, for model-1 bricks (32^3, rank 16) of a real or generated volume.
//
//   ./build/release/bench/tamr_bench_codec --benchmark_counters_tabular=true

#include <benchmark/benchmark.h>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/blas_kernel.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

// 64 bricks of a generated multiscale volume, HOOI rank 16.
const std::vector<TuckerModel<float>>& bricks() {
    static const std::vector<TuckerModel<float>> models = [] {
        const Tensor<float> v = blobs_volume(Shape{128, 128, 128}, 3);
        std::vector<TuckerModel<float>> out(64);
        ScopedBlasThreads single(1);
        default_thread_pool().parallel_for(64, [&](std::size_t b) {
            const std::size_t x = 32 * (b % 4), y = 32 * ((b / 4) % 4), z = 32 * (b / 16);
            const Tensor<float> part = Tensor<float>::from(v.view().sub_box(std::array<std::size_t, 3>{x, y, z},
                                                                          std::array<std::size_t, 3>{32, 32, 32}));
            HooiOptions o;
            o.max_iterations = 3;
            out[b] = hooi<float>(part.view(), std::vector<std::size_t>{16, 16, 16}, o).model;
        });
        return out;
    }();
    return models;
}

void BM_DecodePayload(benchmark::State& state, const char* scheme, bool lossless) {
    std::vector<std::vector<unsigned char>> payloads;
    std::size_t bytes = 0;
    for (const auto& m : bricks()) {
        payloads.push_back(encode_brick(m, parse_quantization_scheme(scheme), {lossless, 3}));
        bytes += payloads.back().size();
    }
    std::vector<float> factors(32 * 16 * 3), core(16 * 16 * 16);
    for (auto _ : state) {
        for (const auto& p : payloads) {
            const BrickPayload b = BrickPayload::parse(p);
            for (std::size_t n = 0; n < 3; ++n) b.factor(n, 16, factors.data() + n * 32 * 16);
            b.core({16, 16, 16}, core.data());
            benchmark::DoNotOptimize(core.data());
        }
    }
    state.counters["bricks/s"] = benchmark::Counter(double(payloads.size()), benchmark::Counter::kIsIterationInvariantRate);
    state.counters["payload_bytes_per_brick"] = double(bytes) / double(payloads.size());
    state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * bytes));
}

BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b8logplus, "U:16lin B:8log+", false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b8logplus_zstd, "U:16lin B:8log+", true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b8logsplus, "U:16lin B:8logs+", false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b12log, "U:16lin B:12log", false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b16lin, "U:16lin B:16lin", false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u16lin_b16lin_zstd, "U:16lin B:16lin", true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_DecodePayload, u32_b32, "U:32 B:32", false)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace tamr

int main(int argc, char** argv) {
    tamr::select_blas_kernel(argv);
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
