// Brick payload decode cost: parse (validation, zstd when on) and dequantization of factors
// and core into float buffers, for model-1 bricks (32^3, rank 16) of a generated volume; and
// the entropy decoding of the rate–distortion mode's coded payloads (BM_DecodeCoded) of the
// cranium CT of ../shared/data (a generated volume where it is absent) at ~1 bit/voxel.
//
//   ./build/release/bench/tamr_bench_codec --benchmark_counters_tabular=true

#include <benchmark/benchmark.h>

#include <filesystem>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/temporary_file.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/array_source.hpp"
#include "tamr/volume/open_volume.hpp"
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

// The coded level-0 payloads of a container built at the default coded brick (44^3: 40 inner) and a
// step near 1 bit/voxel: the cranium at step 66 (tamr compress --bpv 1 picks ~67), or blobs.
struct CodedPayloads {
    std::string volume;
    std::vector<std::vector<unsigned char>> payloads;
    std::uint64_t numbers = 0, inner_voxels = 0;
};

const CodedPayloads& coded_payloads() {
    static const CodedPayloads out = [] {
        CodedPayloads c;
        const std::filesystem::path cranium = std::filesystem::path(TAMR_SOURCE_DIR) / "../shared/data/cranium_ct_256x256x108_int16.nrrd";
        std::unique_ptr<VolumeSource> source;
        Tensor<float> blobs;
        double step = 66;
        if (std::filesystem::exists(cranium)) {
            source = open_volume(cranium.string());
            c.volume = "cranium";
        } else {
            blobs = blobs_volume(Shape{176, 176, 176}, 3);
            source = make_array_source(ArrayView::contiguous(blobs.data(), DType::f32, {176, 176, 176}), "blobs");
            c.volume = "blobs";
            step = 0.004;
        }
        BrickedBuildOptions options;
        options.inner = kCodedBrickEdge - 2 * options.border;  // as tamr compress --step
        options.step.step = step;
        const auto path = reserve_temporary_file(std::filesystem::temp_directory_path() / "tamr_bench_coded.tamr");
        {
            ContainerWriter writer(path, container_header(source->info(), options));
            build_bricked(*source, writer, options);
            writer.finish();
        }
        const auto reader = ContainerReader::open(path);
        const Octree& octree = reader->octree();
        for (std::uint64_t node = 0; node < octree.brick_count(0); ++node) {
            if (reader->entry(node).is_constant()) continue;
            const auto bytes = reader->payload(node);
            c.payloads.emplace_back(bytes.begin(), bytes.end());
            const auto parts = coded_payload_parts(c.payloads.back());
            c.numbers += parts->bits.factor_numbers + parts->bits.core_numbers;
        }
        const Dims3 d = octree.level_dims(0);
        c.inner_voxels = std::uint64_t(d[0]) * d[1] * d[2];
        std::filesystem::remove(path);
        return c;
    }();
    return out;
}

// Entropy decoding and dequantization of every coded level-0 payload (BrickPayload::parse), one
// thread: coded numbers per second, the bound of whole-level decode.
void BM_DecodeCoded(benchmark::State& state) {
    const CodedPayloads& c = coded_payloads();
    for (auto _ : state)
        for (const auto& p : c.payloads) {
            const BrickPayload b = BrickPayload::parse(p);
            benchmark::DoNotOptimize(&b);
        }
    state.SetLabel(c.volume);
    state.counters["numbers/s"] = benchmark::Counter(double(c.numbers), benchmark::Counter::kIsIterationInvariantRate);
    state.counters["payloads"] = double(c.payloads.size());
    state.counters["numbers/voxel"] = double(c.numbers) / double(c.inner_voxels);
    state.counters["voxels/s"] = benchmark::Counter(double(c.inner_voxels), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DecodeCoded)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tamr

int main(int argc, char** argv) {
    tamr::prepare_blas(argv);
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
