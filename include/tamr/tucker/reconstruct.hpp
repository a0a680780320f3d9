#pragma once
// Reconstruction of a tensor from its Tucker or CP model, three ways (Sec. 3.6).

#include <cstddef>
#include <span>

#include "tamr/tensor/tensor.hpp"
#include "tamr/tucker/cp_model.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

/// The TTM chain B x_1 U_1 ... x_N U_N in the cheapest mode order (Sec. 3.6.2).
template <class T>
Tensor<T> reconstruct(const TuckerModel<T>& model);

/// One element by Eq. 3.21, a(i) = sum_r B(r) prod_n U_n(i_n, r_n), contracting the core
/// mode by mode (cost ~ prod R_n). For sparse look-ups.
template <class T>
T reconstruct_element(const TuckerModel<T>& model, std::span<const std::size_t> index);

/// Every element by Eq. 3.21 (slow: numel * prod R_n; tests and small tensors).
template <class T>
Tensor<T> reconstruct_elementwise(const TuckerModel<T>& model);

/// The progressive sum of rank-one tensors B(r) U_1(:,r_1) o ... o U_N(:,r_N) (Eq. 3.20),
/// terms in core order (slow: prod R_n * numel; tests and illustrations).
template <class T>
Tensor<T> reconstruct_progressive(const TuckerModel<T>& model);

/// sum_r lambda_r u_1r o ... o u_Nr as one GEMM U_1 diag(lambda) (U_N o ... o U_2)^T.
template <class T>
Tensor<T> reconstruct(const CpModel<T>& model);

/// The Khatri-Rao (column-wise Kronecker) product of the given factors (all with R columns),
/// the first factor's row index fastest: (prod I_n) x R. An empty list gives a 1 x 0 matrix.
template <class T>
Tensor<T> khatri_rao(std::span<const Tensor<T>> factors);

}  // namespace tamr
