#include "tamr/tensor/unfolding.hpp"

#include <algorithm>
#include <vector>
#include <string>

#include "tamr/core/thread_pool.hpp"
#include "tamr/tensor/blas.hpp"

namespace tamr {

namespace {

constexpr std::size_t kSummandBlock = 4096;

void check_mode(const Shape& shape, std::size_t mode, const char* what) {
    if (mode >= shape.order())
        throw InvalidArgument(std::string(what) + ": mode " + std::to_string(mode) +
                              " of an order-" + std::to_string(shape.order()) + " tensor");
}

// g += op(block) * op(block)^T, formed in T over at most kSummandBlock summands at a time
// and added into double.
template <class T>
void add_gram(TensorView<const T> m, Op op, Tensor<T>& temp, Tensor<double>& g) {
    const std::size_t n = g.dim(0);
    const std::size_t summands = op == Op::none ? m.dim(1) : m.dim(0);
    for (std::size_t s0 = 0; s0 < summands; s0 += kSummandBlock) {
        const std::size_t s = std::min(kSummandBlock, summands - s0);
        TensorView<const T> block =
            op == Op::none ? m.sub_box(std::array<std::size_t, 2>{0, s0}, std::array{n, s})
                           : m.sub_box(std::array<std::size_t, 2>{s0, 0}, std::array{s, n});
        syrk<T>(op, T(1), block, T(0), temp.view());
        const T* src = temp.data();
        double* dst = g.data();
        for (std::size_t i = 0; i < n * n; ++i) dst[i] += static_cast<double>(src[i]);
    }
}

}  // namespace

template <class T>
Tensor<T> unfold(TensorView<const T> a, std::size_t mode) {
    check_mode(a.shape(), mode, "unfold");
    if (!a.is_contiguous()) throw InvalidArgument("unfold: tensor must be contiguous");
    const std::size_t lead = a.shape().product(0, mode);
    const std::size_t dim = a.dim(mode);
    const std::size_t trail = a.shape().product(mode + 1, a.order());
    Tensor<T> out(Shape{dim, lead * trail});
    const T* src = a.data();
    T* dst = out.data();
    for (std::size_t t = 0; t < trail; ++t)
        for (std::size_t i = 0; i < dim; ++i) {
            const T* from = src + lead * (i + dim * t);
            for (std::size_t l = 0; l < lead; ++l) dst[i + dim * (l + lead * t)] = from[l];
        }
    return out;
}

template <class T>
Tensor<double> gram(TensorView<const T> a, std::size_t mode) {
    check_mode(a.shape(), mode, "gram");
    if (!a.is_contiguous()) throw InvalidArgument("gram: tensor must be contiguous");
    const std::size_t lead = a.shape().product(0, mode);
    const std::size_t dim = a.dim(mode);
    const std::size_t trail = a.shape().product(mode + 1, a.order());
    Tensor<double> g(Shape{dim, dim});
    if (a.numel() == 0) return g;
    if (lead == 1 || trail == 1) {
        // Mode 0: A(0) is the I x T matrix itself; last mode: A(N-1)^T is the L x I matrix.
        Tensor<T> temp(Shape{dim, dim});
        if (lead == 1)
            add_gram<T>(TensorView<const T>(a.data(), Shape{dim, trail}), Op::none, temp, g);
        else
            add_gram<T>(TensorView<const T>(a.data(), Shape{lead, dim}), Op::transpose, temp, g);
        return g;
    }
    // Middle modes: G = sum_t A_t^T A_t over the L x I slices, in a fixed number of chunks of
    // slices, each with a private accumulator, merged in chunk order: the same sums in the same
    // order whatever the thread count (reproducible containers, issue 18). Four chunks: the
    // accumulators are I x I doubles each, and four threads already saturate these sums.
    constexpr std::size_t kChunks = 4;
    const std::size_t chunks = std::min(trail, kChunks);
    ThreadPool& pool = default_thread_pool();
    const bool parallel = !ThreadPool::in_parallel_region() && pool.size() > 1 && trail >= 2 * pool.size();
    std::vector<Tensor<double>> locals(chunks);
    auto run_chunk = [&](std::size_t c) {
        const std::size_t t0 = trail * c / chunks, t1 = trail * (c + 1) / chunks;
        Tensor<T> temp(Shape{dim, dim});
        Tensor<double> local(Shape{dim, dim});
        for (std::size_t t = t0; t < t1; ++t)
            add_gram<T>(TensorView<const T>(a.data() + t * lead * dim, Shape{lead, dim}),
                        Op::transpose, temp, local);
        locals[c] = std::move(local);
    };
    if (parallel) {
        ScopedBlasThreads single(1);
        pool.parallel_for(chunks, run_chunk);
    } else {
        for (std::size_t c = 0; c < chunks; ++c) run_chunk(c);
    }
    for (const Tensor<double>& local : locals)
        for (std::size_t i = 0; i < dim * dim; ++i) g.data()[i] += local.data()[i];
    return g;
}

template Tensor<float> unfold(TensorView<const float>, std::size_t);
template Tensor<double> unfold(TensorView<const double>, std::size_t);
template Tensor<double> gram(TensorView<const float>, std::size_t);
template Tensor<double> gram(TensorView<const double>, std::size_t);

}  // namespace tamr
