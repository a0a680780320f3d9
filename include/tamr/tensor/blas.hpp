#pragma once
// Thin wrappers over CBLAS (OpenBLAS) for column-major matrices held as order-2 TensorViews:
// rows = dim(0), columns = dim(1), leading dimension = stride(1); stride(0) must be 1.
// Shapes are checked and a mismatch throws InvalidArgument.

#include "tamr/tensor/tensor.hpp"

namespace tamr {

enum class Op { none, transpose };

/// c = alpha * op(a) * op(b) + beta * c.
template <class T>
void gemm(Op op_a, Op op_b, T alpha, TensorView<const T> a, TensorView<const T> b, T beta,
          TensorView<T> c);

/// The Gram matrix c = alpha * op(a) * op(a)^T + beta * c, symmetric; both triangles are
/// written. op = none: a*a^T (rows x rows); op = transpose: a^T*a (columns x columns).
template <class T>
void syrk(Op op, T alpha, TensorView<const T> a, T beta, TensorView<T> c);

/// Threads OpenBLAS uses for one call (1 inside thread-pool tasks, all cores otherwise; 1 under a
/// tight address-space limit, tamr/tensor/blas_kernel.hpp).
int blas_threads();
void set_blas_threads(int threads);

/// Sets the OpenBLAS thread count for a scope and restores it afterwards.
class ScopedBlasThreads {
public:
    /// OpenBLAS's thread count is one setting of the process: scopes on several threads at once
    /// share it. The first scope to open sets `threads` and remembers the count before; the
    /// last to close restores it (a scope opened while others with another count are open
    /// changes nothing). So concurrent scopes never leave the process at their count.
    explicit ScopedBlasThreads(int threads);
    ~ScopedBlasThreads();
    ScopedBlasThreads(const ScopedBlasThreads&) = delete;
    ScopedBlasThreads& operator=(const ScopedBlasThreads&) = delete;
};

/// Checks that a view can be passed to BLAS as a matrix (order 2, unit row stride);
/// throws InvalidArgument naming `what` otherwise.
template <class T>
void require_matrix(TensorView<T> m, const char* what);

}  // namespace tamr
