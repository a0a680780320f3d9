#pragma once
// Thin wrappers over LAPACKE for the decompositions (Sec. 3.3, App. B; Alg. 8).
// Matrices are column-major order-2 tensors (see blas.hpp). LAPACK failures throw
// NumericalError; shape errors throw InvalidArgument.

#include <cstdint>
#include <vector>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// Leading eigenpairs of a symmetric matrix.
template <class T>
struct EigenPairs {
    std::vector<T> values;  ///< count entries, descending
    Tensor<T> vectors;      ///< n x count, orthonormal columns, vectors(:,j) for values[j]
};

/// The `count` largest eigenvalues (algebraically) of the symmetric n x n matrix `a` and their
/// eigenvectors: LAPACK syevr computing only those (range 'I') when count < n/8, else syevd
/// on all pairs (faster there). 1 <= count <= n.
template <class T>
EigenPairs<T> symmetric_eigen_top(TensorView<const T> a, std::size_t count);

/// Thin SVD pieces.
template <class T>
struct SingularVectors {
    std::vector<T> values;  ///< count singular values, descending
    Tensor<T> left;         ///< m x count, the leading left singular vectors
};

/// The `count` leading left singular vectors of the m x n matrix `a` (LAPACK gesdd, no right
/// vectors kept: jobz 'O' overwrites a private copy). 1 <= count <= min(m, n).
template <class T>
SingularVectors<T> svd_left(TensorView<const T> a, std::size_t count);

/// Full thin SVD a = u * diag(s) * vt with k = min(m, n) (LAPACK gesdd, jobz 'S').
template <class T>
struct Svd {
    Tensor<T> u;  ///< m x k
    std::vector<T> s;
    Tensor<T> vt;  ///< k x n
};
template <class T>
Svd<T> svd(TensorView<const T> a);

/// The Moore-Penrose pseudo-inverse (n x m) of the m x n matrix a, via the SVD; singular values
/// below max(m, n) * eps * s_max count as zero (used by Alg. 7 and CP-ALS, Alg. 17).
template <class T>
Tensor<T> pseudo_inverse(TensorView<const T> a);

/// An m x r matrix with orthonormal columns: the Q of a QR (geqrf + orgqr) of a seeded
/// standard normal matrix. Deterministic for a seed. 1 <= r <= m.
template <class T>
Tensor<T> random_orthonormal(std::size_t m, std::size_t r, std::uint64_t seed);

}  // namespace tamr
