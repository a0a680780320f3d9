#pragma once
// Non-iterative Tucker decompositions: HOSVD (Sec. 3.3.2), HOEIGS (Alg. 8), ST-HOSVD
// (sequentially truncated, Vannieuwenhoven et al. 2012; beyond the thesis), and the choice of
// ranks for a relative error target.

#include <cstddef>
#include <span>
#include <vector>

#include "tamr/core/timer.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

/// How the leading R_n vectors of a mode are found: the SVD of the unfolding (HOSVD) or the
/// symmetric eigendecomposition of its Gram matrix (HOEIGS, Alg. 8). Same subspaces.
enum class ModeSolver { svd, eig };

/// The leading `rank` left singular vectors of A(mode), I_mode x rank, orthonormal.
/// Phases timed into `times` (may be null): "unfold" and "svd", or "gram" and "eig".
template <class T>
Tensor<T> leading_basis(TensorView<const T> a, std::size_t mode, std::size_t rank, ModeSolver solver,
                        PhaseTimes* times = nullptr);

/// The core of orthonormal factors, B = A x_1 U_1^T ... x_N U_N^T (Alg. 6), cheapest order.
template <class T>
Tensor<T> core_from_orthonormal(TensorView<const T> a, std::span<const Tensor<T>> factors);

/// The core of any full-column-rank factors, B = A x_1 U_1^+ ... x_N U_N^+ (Alg. 7).
template <class T>
Tensor<T> core_from_pseudo_inverse(TensorView<const T> a, std::span<const Tensor<T>> factors);

/// Truncated HOSVD with ranks[n] leading vectors per mode; `a` contiguous, 1 <= R_n <= I_n
/// (throws InvalidArgument otherwise). solver = eig gives the HOEIGS.
template <class T>
TuckerModel<T> hosvd(TensorView<const T> a, std::span<const std::size_t> ranks,
                     ModeSolver solver = ModeSolver::svd, PhaseTimes* times = nullptr);

/// ST-HOSVD: mode by mode (0, 1, ...), each basis from the tensor already projected on the
/// previous modes, so later modes work on a shrunken tensor.
template <class T>
TuckerModel<T> st_hosvd(TensorView<const T> a, std::span<const std::size_t> ranks,
                        ModeSolver solver = ModeSolver::eig, PhaseTimes* times = nullptr);

/// ST-HOSVD that picks the ranks itself: per mode the smallest R_n whose discarded Gram
/// eigenvalue tail is at most relative_error^2 * ||A||^2 / N, which bounds the relative error
/// ||A - A~|| / ||A|| by relative_error. 0 < relative_error < 1 (throws InvalidArgument).
template <class T>
TuckerModel<T> st_hosvd_for_error(TensorView<const T> a, double relative_error,
                                  PhaseTimes* times = nullptr);

/// Throws InvalidArgument unless ranks has one entry per mode with 1 <= R_n <= I_n.
void check_ranks(const Shape& dims, std::span<const std::size_t> ranks);

}  // namespace tamr
