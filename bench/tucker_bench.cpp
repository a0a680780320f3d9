// The thesis's Table 7.2 redone: the steps of the initial decomposition (HOOI, three ALS
// iterations, R = I/2, random orthonormal init) on I^3 float volumes, with the GEMM rate of
// this machine measured in the same run and the efficiency of TTM and HOOI against it.
//
//   ./build/release/bench/tamr_bench_tucker --benchmark_counters_tabular=true
//   ./build/release/bench/tamr_bench_tucker --benchmark_filter='/256'   (one size)

#include <benchmark/benchmark.h>

#include <map>

#include "tamr/core/timer.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/blas_kernel.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tensor/unfolding.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

// sgemm FLOP/s for large squares on all threads: the bound every product here is held to.
double gemm_rate() {
    static const double rate = [] {
        const std::size_t n = 2048;
        Tensor<float> a = blobs_volume(Shape{n, n, 1}, 1), b = a, c(Shape{n, n});
        a.reshape(Shape{n, n});
        b.reshape(Shape{n, n});
        gemm<float>(Op::none, Op::none, 1.f, a.view(), b.view(), 0.f, c.view());
        double best = 0;
        for (int i = 0; i < 3; ++i) {
            Stopwatch w;
            gemm<float>(Op::none, Op::none, 1.f, a.view(), b.view(), 0.f, c.view());
            best = std::max(best, 2.0 * n * n * n / w.seconds());
        }
        return best;
    }();
    return rate;
}

// The volume of each size, generated once (the bonsai/hazelnut stand-ins of Table 7.2).
const Tensor<float>& volume(std::size_t size) {
    static std::map<std::size_t, Tensor<float>> cache;
    auto it = cache.find(size);
    if (it == cache.end()) it = cache.emplace(size, blobs_volume(Shape{size, size, size}, 3)).first;
    return it->second;
}

void report(benchmark::State& state, double flops_per_run) {
    state.counters["FLOP/s"] = benchmark::Counter(flops_per_run, benchmark::Counter::kIsIterationInvariantRate);
    state.counters["gemm_FLOP/s"] = gemm_rate();
    state.counters["efficiency"] =
        benchmark::Counter(flops_per_run / gemm_rate(), benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Gemm(benchmark::State& state) {
    const std::size_t n = static_cast<std::size_t>(state.range(0));
    Tensor<float> a(Shape{n, n}), b(Shape{n, n}), c(Shape{n, n});
    a.fill(1.f);
    b.fill(0.5f);
    for (auto _ : state) gemm<float>(Op::none, Op::none, 1.f, a.view(), b.view(), 0.f, c.view());
    report(state, 2.0 * n * n * n);
}

// The critical TTM (Fig. 3.14a): the full tensor times U_n^T, I^3 -> R x I x I (mode 1;
// the second argument picks the mode: 0, 1, 2 = the thesis's modes 1, 2, 3).
void BM_CriticalTtm(benchmark::State& state) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const std::size_t mode = static_cast<std::size_t>(state.range(1));
    const Tensor<float>& a = volume(i);
    const Tensor<float> u = random_orthonormal<float>(i, r, 1);
    Shape shape = a.shape();
    shape[mode] = r;
    Tensor<float> out(shape);
    for (auto _ : state) ttm<float>(a.view(), mode, u.view(), Op::transpose, out.view());
    report(state, ttm_flops(a.shape(), mode, r));
}

// The other TTMs: on the once-projected tensor, R x I x I -> R x I x R (mode 3) and
// R x I x I -> R x R x I (mode 2, a GEMM per slice).
void BM_OtherTtm(benchmark::State& state) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const std::size_t mode = static_cast<std::size_t>(state.range(1));
    const Tensor<float> t = ttm<float>(volume(i).view(), 0, random_orthonormal<float>(i, r, 1).view(), Op::transpose);
    const Tensor<float> u = random_orthonormal<float>(i, r, 2);
    Shape shape = t.shape();
    shape[mode] = r;
    Tensor<float> out(shape);
    for (auto _ : state) ttm<float>(t.view(), mode, u.view(), Op::transpose, out.view());
    report(state, ttm_flops(t.shape(), mode, r));
}

// The projected tensor P (I x R x R) whose mode-1 basis HOOI needs each step.
Tensor<float> projected(std::size_t i) {
    const std::size_t r = i / 2;
    const Tensor<float>& a = volume(i);
    const Tensor<float> u = random_orthonormal<float>(i, r, 3);
    const Tensor<float> t = ttm<float>(a.view(), 2, u.view(), Op::transpose);
    return ttm<float>(t.view(), 1, u.view(), Op::transpose);
}

void BM_Gram(benchmark::State& state) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const Tensor<float> p = projected(i);
    for (auto _ : state) benchmark::DoNotOptimize(gram<float>(p.view(), 0));
    report(state, double(i) * double(i) * double(r) * double(r));
}

void BM_Eig(benchmark::State& state) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const Tensor<double> g = gram<float>(projected(i).view(), 0);
    for (auto _ : state) benchmark::DoNotOptimize(symmetric_eigen_top<double>(g.view(), r));
}

void BM_Svd(benchmark::State& state) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const Tensor<float> p = unfold<float>(projected(i).view(), 0);
    for (auto _ : state) benchmark::DoNotOptimize(svd_left<float>(p.view(), r));
}

// Useful FLOPs of one HOOI iteration of an I^3 tensor at rank R, as hooi() runs it: two
// products on the full tensor (2 I^3 R each), the rest on shrunken ones, and the Gram matrices
// of HOEIGS (I^2 R^2 per mode). The EIG/SVD (LAPACK) are not counted.
double hooi_iteration_flops(double i, double r, bool with_gram) {
    const double ttm = 2 * (2 * i * i * i * r) + 2 * i * i * r * r + 2 * (2 * i * i * r * r) + 2 * i * r * r * r;
    return ttm + (with_gram ? 3 * i * i * r * r : 0);
}

void hooi_bench(benchmark::State& state, ModeSolver solver) {
    const std::size_t i = static_cast<std::size_t>(state.range(0)), r = i / 2;
    const Tensor<float>& a = volume(i);
    HooiOptions options;
    options.solver = solver;
    options.max_iterations = 3;
    options.tolerance = 0;  // always three iterations, as in Table 7.2
    PhaseTimes phases;
    std::size_t runs = 0;
    for (auto _ : state) {
        HooiResult<float> result = hooi<float>(a.view(), std::vector<std::size_t>(3, r), options);
        phases.merge(result.times);
        ++runs;
    }
    report(state, 3 * hooi_iteration_flops(double(i), double(r), solver == ModeSolver::eig));
    for (const auto& [phase, seconds] : phases.all()) state.counters[phase + "_s"] = seconds / double(runs);
}

void BM_Hosvd(benchmark::State& state) { hooi_bench(state, ModeSolver::svd); }
void BM_Hoeigs(benchmark::State& state) { hooi_bench(state, ModeSolver::eig); }

BENCHMARK(BM_Gemm)->Arg(512)->Arg(2048)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CriticalTtm)->ArgsProduct({{64, 256, 512}, {0, 1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_OtherTtm)->ArgsProduct({{64, 256, 512}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Gram)->Arg(64)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Eig)->Arg(64)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Svd)->Arg(64)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Hosvd)->Arg(64)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_Hoeigs)->Arg(64)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace
}  // namespace tamr

int main(int argc, char** argv) {
    tamr::prepare_blas(argv);
    benchmark::AddCustomContext("blas_kernel", tamr::blas_kernel_name());
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
