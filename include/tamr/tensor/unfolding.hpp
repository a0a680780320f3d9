#pragma once
// Mode-n unfoldings A(n) (Sec. 3.2, Fig. 3.5): the I_n x prod(other dims) matrix whose column
// index runs over the other indices in column-major order (Kolda & Bader 2009 convention).

#include <cstddef>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// A(n) as a new I_n x (numel / I_n) matrix. `a` must be contiguous. Needed only where LAPACK
/// wants the matrix itself (the SVD in HOSVD); products never materialize it.
template <class T>
Tensor<T> unfold(TensorView<const T> a, std::size_t mode);

/// The Gram (covariance) matrix A(n) A(n)^T, I_n x I_n, accumulated in double whatever T is
/// (DESIGN.md: double accumulation where error grows with size). BLAS syrk over the slices of
/// the unfolding in place; for float input, blocks of at most 4096 summands are formed in
/// float and added in double. `a` must be contiguous.
template <class T>
Tensor<double> gram(TensorView<const T> a, std::size_t mode);

}  // namespace tamr
