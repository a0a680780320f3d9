#pragma once
// The CP (CANDECOMP/PARAFAC) model A ~ sum_r lambda_r u_1r o u_2r o ... o u_Nr (Sec. 3.3.1,
// Eq. 3.13): R weights and one factor matrix U_n (I_n x R, unit-norm columns) per mode.

#include <cstddef>
#include <vector>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

template <class T>
struct CpModel {
    std::vector<T> lambda;           ///< R weights, descending after cp_als
    std::vector<Tensor<T>> factors;  ///< factors[n] is I_n x R

    std::size_t order() const { return factors.size(); }
    std::size_t rank() const { return lambda.size(); }
    Shape dims() const;
    /// Number of coefficients R + sum I_n R.
    std::size_t nnc() const;
    std::size_t storage_bytes(std::size_t bytes_per_coefficient = sizeof(T)) const {
        return nnc() * bytes_per_coefficient;
    }
    /// Throws InvalidArgument unless every factor has R columns.
    void validate() const;
};

}  // namespace tamr
