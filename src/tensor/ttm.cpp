#include "tamr/tensor/ttm.hpp"

#include <algorithm>
#include <numeric>
#include <string>

#include "tamr/core/thread_pool.hpp"

namespace tamr {

namespace {

// Per-slice GEMMs smaller than this are one task each; bigger ones are cut into row blocks.
constexpr double kSliceParallelFlops = 64.0 * 1024 * 1024;
// First and last mode products are cut into blocks of at least this many columns (rows).
constexpr std::size_t kMinBlock = 512;
constexpr std::size_t kBlocks = 32;

template <class T>
void check_ttm(TensorView<const T> a, std::size_t mode, TensorView<const T> m, Op op,
               TensorView<T> out) {
    if (mode >= a.order())
        throw InvalidArgument("ttm: mode " + std::to_string(mode) + " of an order-" +
                              std::to_string(a.order()) + " tensor");
    require_matrix(m, "ttm matrix");
    const std::size_t rows = op == Op::none ? m.dim(0) : m.dim(1);
    const std::size_t cols = op == Op::none ? m.dim(1) : m.dim(0);
    if (cols != a.dim(mode))
        throw InvalidArgument("ttm: matrix has " + std::to_string(cols) + " columns, mode " +
                              std::to_string(mode) + " has dim " + std::to_string(a.dim(mode)));
    Shape expected = a.shape();
    expected[mode] = rows;
    if (!(out.shape() == expected))
        throw InvalidArgument("ttm: result is " + out.shape().to_string() + ", expected " +
                              expected.to_string());
    if (!a.is_contiguous() || !out.is_contiguous())
        throw InvalidArgument("ttm: tensors must be contiguous");
}

}  // namespace

double ttm_flops(const Shape& a, std::size_t mode, std::size_t rows_of_op_m) {
    (void)mode;
    return 2.0 * static_cast<double>(a.numel()) * static_cast<double>(rows_of_op_m);
}

template <class T>
void ttm(TensorView<const T> a, std::size_t mode, TensorView<const T> m, Op op, TensorView<T> out) {
    check_ttm(a, mode, m, op, out);
    const std::size_t in_dim = a.dim(mode);
    const std::size_t out_dim = out.dim(mode);
    const std::size_t lead = a.shape().product(0, mode);
    const std::size_t trail = a.shape().product(mode + 1, a.order());
    if (out.numel() == 0) return;
    ThreadPool& pool = default_thread_pool();
    const bool may_fan_out = !ThreadPool::in_parallel_region() && pool.size() > 1;
    if (lead == 1 || trail == 1) {
        // Mode 0: out (J x T) = op(m) (J x I) * A (I x T). Last mode: out (L x J) =
        // A (L x I) * op(m)^T. One big GEMM, cut into blocks of output columns (mode 0) or
        // rows (last mode) that run on the pool with one BLAS thread each: measured faster
        // than one multithreaded call for these flat shapes (docs/decisions.md, "TTM").
        const bool first_mode = lead == 1;
        const std::size_t extent = first_mode ? trail : lead;
        // Blocks of output columns independent of the thread count (reproducible results,
        // issue 18): each runs on one BLAS thread, on the pool where it has more than one.
        const std::size_t blocks = std::max<std::size_t>(1, std::min(extent / kMinBlock, kBlocks));
        const Op op_rhs = op == Op::none ? Op::transpose : Op::none;
        auto block = [&](std::size_t b) {
            const std::size_t begin = extent * b / blocks, end = extent * (b + 1) / blocks;
            if (first_mode) {
                TensorView<const T> a_cols(a.data() + begin * in_dim, Shape{in_dim, end - begin});
                TensorView<T> out_cols(out.data() + begin * out_dim, Shape{out_dim, end - begin});
                gemm<T>(op, Op::none, T(1), m, a_cols, T(0), out_cols);
            } else {
                const std::size_t strides[] = {1, lead};
                TensorView<const T> a_rows(a.data() + begin, Shape{end - begin, in_dim}, strides);
                TensorView<T> out_rows(out.data() + begin, Shape{end - begin, out_dim}, strides);
                gemm<T>(Op::none, op_rhs, T(1), a_rows, m, T(0), out_rows);
            }
        };
        ScopedBlasThreads single(1);
        if (blocks > 1 && may_fan_out) {
            pool.parallel_for(blocks, block);
        } else {
            for (std::size_t b = 0; b < blocks; ++b) block(b);
        }
        return;
    }
    // Middle modes: slice t of A is L x I; out_t (L x J) = A_t * op(m)^T, always on
    // single-threaded BLAS (as the first and last modes: multithreaded BLAS cuts the output
    // where its thread count says, and its kernels round differently at the cuts). A slice
    // under 64 MFLOP is one task; a bigger one is cut into min(L / 512, 32) blocks of rows fixed
    // by the shape. Tasks run on the pool where it has more than one thread.
    const Op op_rhs = op == Op::none ? Op::transpose : Op::none;
    const double slice_flops = 2.0 * static_cast<double>(lead * in_dim * out_dim);
    const std::size_t row_blocks =
        slice_flops < kSliceParallelFlops ? 1 : std::max<std::size_t>(1, std::min(lead / kMinBlock, kBlocks));
    auto task = [&](std::size_t k) {
        const std::size_t t = k / row_blocks, b = k % row_blocks;
        const std::size_t begin = lead * b / row_blocks, end = lead * (b + 1) / row_blocks;
        const std::size_t strides[] = {1, lead};
        TensorView<const T> a_t(a.data() + t * lead * in_dim + begin, Shape{end - begin, in_dim}, strides);
        TensorView<T> out_t(out.data() + t * lead * out_dim + begin, Shape{end - begin, out_dim}, strides);
        gemm<T>(Op::none, op_rhs, T(1), a_t, m, T(0), out_t);
    };
    const std::size_t tasks = trail * row_blocks;
    ScopedBlasThreads single(1);
    if (may_fan_out && tasks >= 2) {
        pool.parallel_for(tasks, task);
    } else {
        for (std::size_t k = 0; k < tasks; ++k) task(k);
    }
}

template <class T>
Tensor<T> ttm(TensorView<const T> a, std::size_t mode, TensorView<const T> m, Op op) {
    if (mode >= a.order())
        throw InvalidArgument("ttm: mode " + std::to_string(mode) + " of an order-" +
                              std::to_string(a.order()) + " tensor");
    require_matrix(m, "ttm matrix");
    Shape shape = a.shape();
    shape[mode] = op == Op::none ? m.dim(0) : m.dim(1);
    Tensor<T> out(shape, uninitialized);
    ttm<T>(a, mode, m, op, out.view());
    return out;
}

std::vector<std::size_t> cheapest_mode_order(std::span<const std::size_t> from,
                                             std::span<const std::size_t> to) {
    if (from.size() != to.size()) throw InvalidArgument("cheapest_mode_order: dims differ in order");
    std::vector<std::size_t> order(from.size());
    std::iota(order.begin(), order.end(), 0);
    if (from.size() > 4) return order;
    std::vector<std::size_t> best = order;
    double best_flops = -1;
    do {
        std::vector<double> dims(from.begin(), from.end());
        double flops = 0;
        for (std::size_t n : order) {
            double numel = 1;
            for (double d : dims) numel *= d;
            flops += 2.0 * numel * static_cast<double>(to[n]);
            dims[n] = static_cast<double>(to[n]);
        }
        if (best_flops < 0 || flops < best_flops) {
            best_flops = flops;
            best = order;
        }
    } while (std::next_permutation(order.begin(), order.end()));
    return best;
}

template <class T>
void multi_ttm(TensorView<const T> a, std::span<const TensorView<const T>> matrices, Op op,
               Tensor<T>& result, Tensor<T>& scratch) {
    if (matrices.size() != a.order())
        throw InvalidArgument("multi_ttm: " + std::to_string(matrices.size()) +
                              " matrices for an order-" + std::to_string(a.order()) + " tensor");
    // Order only the modes that take part: a skipped mode costs nothing wherever it stands.
    std::vector<std::size_t> active, from, to;
    for (std::size_t n = 0; n < a.order(); ++n) {
        const auto& m = matrices[n];
        if (m.order() == 0) continue;
        require_matrix(m, "multi_ttm matrix");
        active.push_back(n);
        from.push_back(a.dim(n));
        to.push_back(op == Op::none ? m.dim(0) : m.dim(1));
    }
    if (active.empty()) {
        result.resize(a.shape());
        copy<T, T>(a, result.view());
        return;
    }
    const std::vector<std::size_t> order = cheapest_mode_order(from, to);
    // Ping-pong between the two buffers so that the last product lands in `result`.
    Tensor<T>* buffers[2] = {&result, &scratch};
    std::size_t target = order.size() % 2 == 1 ? 0 : 1;
    TensorView<const T> input = a;
    Shape shape = a.shape();
    for (std::size_t k = 0; k < order.size(); ++k) {
        const std::size_t n = active[order[k]];
        shape[n] = to[order[k]];
        Tensor<T>& out = *buffers[target];
        out.resize(shape);
        ttm<T>(input, n, matrices[n], op, out.view());
        input = out.view();
        target ^= 1;
    }
}

template <class T>
Tensor<T> multi_ttm(TensorView<const T> a, std::span<const TensorView<const T>> matrices, Op op) {
    Tensor<T> result, scratch;
    multi_ttm<T>(a, matrices, op, result, scratch);
    return result;
}

template void ttm(TensorView<const float>, std::size_t, TensorView<const float>, Op, TensorView<float>);
template void ttm(TensorView<const double>, std::size_t, TensorView<const double>, Op,
                  TensorView<double>);
template Tensor<float> ttm(TensorView<const float>, std::size_t, TensorView<const float>, Op);
template Tensor<double> ttm(TensorView<const double>, std::size_t, TensorView<const double>, Op);
template Tensor<float> multi_ttm(TensorView<const float>, std::span<const TensorView<const float>>, Op);
template void multi_ttm(TensorView<const float>, std::span<const TensorView<const float>>, Op, Tensor<float>&,
                        Tensor<float>&);
template void multi_ttm(TensorView<const double>, std::span<const TensorView<const double>>, Op,
                        Tensor<double>&, Tensor<double>&);
template Tensor<double> multi_ttm(TensorView<const double>, std::span<const TensorView<const double>>,
                                  Op);

}  // namespace tamr
