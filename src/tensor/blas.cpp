#include "tamr/tensor/blas.hpp"

#include <mutex>

#include <cblas.h>

#include <string>

namespace tamr {

template <class T>
void require_matrix(TensorView<T> m, const char* what) {
    if (m.order() != 2)
        throw InvalidArgument(std::string(what) + ": expected a matrix, got order " +
                              std::to_string(m.order()));
    if (m.dim(0) > 1 && m.stride(0) != 1)
        throw InvalidArgument(std::string(what) + ": matrix rows must be contiguous");
    if (m.dim(1) > 1 && m.stride(1) < m.dim(0))
        throw InvalidArgument(std::string(what) + ": leading dimension below the row count");
}

namespace {

CBLAS_TRANSPOSE to_cblas(Op op) { return op == Op::none ? CblasNoTrans : CblasTrans; }

template <class T>
int leading_dim(TensorView<T> m) {
    return static_cast<int>(std::max<std::size_t>({1, m.dim(0), m.dim(1) > 1 ? m.stride(1) : 1}));
}

std::string shape_mismatch(const char* what, std::size_t got, std::size_t want) {
    return std::string(what) + ": inner dimension " + std::to_string(got) + " does not match " +
           std::to_string(want);
}

}  // namespace

template <class T>
void gemm(Op op_a, Op op_b, T alpha, TensorView<const T> a, TensorView<const T> b, T beta,
          TensorView<T> c) {
    require_matrix(a, "gemm a");
    require_matrix(b, "gemm b");
    require_matrix(c, "gemm c");
    const std::size_t m = op_a == Op::none ? a.dim(0) : a.dim(1);
    const std::size_t k = op_a == Op::none ? a.dim(1) : a.dim(0);
    const std::size_t kb = op_b == Op::none ? b.dim(0) : b.dim(1);
    const std::size_t n = op_b == Op::none ? b.dim(1) : b.dim(0);
    if (k != kb) throw InvalidArgument(shape_mismatch("gemm", kb, k));
    if (c.dim(0) != m || c.dim(1) != n)
        throw InvalidArgument("gemm: result is " + c.shape().to_string() + ", expected " +
                              std::to_string(m) + "x" + std::to_string(n));
    if (m == 0 || n == 0) return;
    if (k == 0) {
        for (std::size_t j = 0; j < n; ++j)
            for (std::size_t i = 0; i < m; ++i) c(i, j) = beta == T(0) ? T(0) : beta * c(i, j);
        return;
    }
    const int im = static_cast<int>(m), in = static_cast<int>(n), ik = static_cast<int>(k);
    if constexpr (std::is_same_v<T, float>)
        cblas_sgemm(CblasColMajor, to_cblas(op_a), to_cblas(op_b), im, in, ik, alpha, a.data(),
                    leading_dim(a), b.data(), leading_dim(b), beta, c.data(), leading_dim(c));
    else
        cblas_dgemm(CblasColMajor, to_cblas(op_a), to_cblas(op_b), im, in, ik, alpha, a.data(),
                    leading_dim(a), b.data(), leading_dim(b), beta, c.data(), leading_dim(c));
}

template <class T>
void syrk(Op op, T alpha, TensorView<const T> a, T beta, TensorView<T> c) {
    require_matrix(a, "syrk a");
    require_matrix(c, "syrk c");
    const std::size_t n = op == Op::none ? a.dim(0) : a.dim(1);
    const std::size_t k = op == Op::none ? a.dim(1) : a.dim(0);
    if (c.dim(0) != n || c.dim(1) != n)
        throw InvalidArgument("syrk: result is " + c.shape().to_string() + ", expected " +
                              std::to_string(n) + "x" + std::to_string(n));
    if (n == 0) return;
    if (k == 0) {
        for (std::size_t j = 0; j < n; ++j)
            for (std::size_t i = 0; i < n; ++i) c(i, j) = beta == T(0) ? T(0) : beta * c(i, j);
        return;
    }
    const int in = static_cast<int>(n), ik = static_cast<int>(k);
    if constexpr (std::is_same_v<T, float>)
        cblas_ssyrk(CblasColMajor, CblasUpper, to_cblas(op), in, ik, alpha, a.data(), leading_dim(a),
                    beta, c.data(), leading_dim(c));
    else
        cblas_dsyrk(CblasColMajor, CblasUpper, to_cblas(op), in, ik, alpha, a.data(), leading_dim(a),
                    beta, c.data(), leading_dim(c));
    for (std::size_t j = 0; j < n; ++j)
        for (std::size_t i = j + 1; i < n; ++i) c(i, j) = c(j, i);
}

int blas_threads() { return openblas_get_num_threads(); }
void set_blas_threads(int threads) { openblas_set_num_threads(std::max(1, threads)); }

template void require_matrix(TensorView<float>, const char*);
template void require_matrix(TensorView<double>, const char*);
template void require_matrix(TensorView<const float>, const char*);
template void require_matrix(TensorView<const double>, const char*);
template void gemm(Op, Op, float, TensorView<const float>, TensorView<const float>, float,
                   TensorView<float>);
template void gemm(Op, Op, double, TensorView<const double>, TensorView<const double>, double,
                   TensorView<double>);
template void syrk(Op, float, TensorView<const float>, float, TensorView<float>);
template void syrk(Op, double, TensorView<const double>, double, TensorView<double>);

namespace {

std::mutex scope_mutex;
int open_scopes = 0;
int saved_threads = 0;

}  // namespace

ScopedBlasThreads::ScopedBlasThreads(int threads) {
    std::lock_guard lock(scope_mutex);
    if (open_scopes++ == 0) {
        saved_threads = blas_threads();
        set_blas_threads(threads);
    }
}

ScopedBlasThreads::~ScopedBlasThreads() {
    std::lock_guard lock(scope_mutex);
    if (--open_scopes == 0) set_blas_threads(saved_threads);
}

}  // namespace tamr
