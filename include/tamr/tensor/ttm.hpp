#pragma once
// The n-mode product (tensor times matrix, TTM; Sec. 3.2, App. C): out = a x_mode op(m), where
// op(m) is J x I_mode and out has dim J in `mode`. Computed as GEMMs on the unfolding without
// copying it: with L = prod of the dims before `mode` and T = prod of those after, a is
// T slices of L x I_mode; mode 0 is one GEMM op(m) * A, the last mode one GEMM A * op(m)^T,
// other modes a GEMM per slice (run on the thread pool with single-threaded BLAS when there
// are enough slices; inside a pool task they run sequentially).

#include <cstddef>
#include <span>
#include <vector>

#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// out = a x_mode op(m). `a` and `out` must be contiguous; out.shape() must equal a.shape()
/// with dim(mode) replaced by the rows of op(m). Throws InvalidArgument on any mismatch.
template <class T>
void ttm(TensorView<const T> a, std::size_t mode, TensorView<const T> m, Op op, TensorView<T> out);

/// The same, allocating the result.
template <class T>
Tensor<T> ttm(TensorView<const T> a, std::size_t mode, TensorView<const T> m, Op op = Op::none);

/// Useful floating-point operations of a x_mode op(m): 2 * numel(a) * J.
double ttm_flops(const Shape& a, std::size_t mode, std::size_t rows_of_op_m);

/// The order in which to apply one product per mode (mode n taking dim from[n] to to[n]) that
/// costs the fewest FLOPs; with N <= 4 every order is tried (Sec. 3.6.2: the intermediate should
/// stay small); beyond 4 modes the natural order. Ties keep the lower mode first.
std::vector<std::size_t> cheapest_mode_order(std::span<const std::size_t> from,
                                             std::span<const std::size_t> to);

/// a x_1 op(m_1) x_2 op(m_2) ... in the cheapest order. matrices.size() must equal the order
/// of a; an empty view (order 0) skips its mode.
template <class T>
Tensor<T> multi_ttm(TensorView<const T> a, std::span<const TensorView<const T>> matrices, Op op);

/// The same into `result`, with `scratch` for intermediates; both are resized as needed and
/// keep their capacity, so a loop that calls this again allocates nothing (HOOI, decoding).
/// `a` must not live in either buffer.
template <class T>
void multi_ttm(TensorView<const T> a, std::span<const TensorView<const T>> matrices, Op op,
               Tensor<T>& result, Tensor<T>& scratch);

}  // namespace tamr
