#pragma once
// The Tucker model A ~ B x_1 U_1 x_2 U_2 ... x_N U_N (Sec. 3.3.2, Eq. 3.14): a core B of
// ranks R_1 x ... x R_N and one factor matrix U_n (I_n x R_n) per mode.

#include <cstddef>
#include <span>
#include <vector>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

template <class T>
struct TuckerModel {
    Tensor<T> core;                  ///< R_1 x ... x R_N
    std::vector<Tensor<T>> factors;  ///< factors[n] is I_n x R_n

    std::size_t order() const { return factors.size(); }
    /// I_1 x ... x I_N, the dims of the approximated tensor.
    Shape dims() const;
    /// R_1 x ... x R_N, the dims of the core.
    Shape ranks() const { return core.shape(); }

    /// Number of coefficients NNC = prod R_n + sum I_n R_n (DESIGN.md, "Evaluation").
    std::size_t nnc() const;
    /// Bytes to store the coefficients at `bytes_per_coefficient` each (default: sizeof(T)).
    std::size_t storage_bytes(std::size_t bytes_per_coefficient = sizeof(T)) const {
        return nnc() * bytes_per_coefficient;
    }

    /// The rank-(K_1, ..., K_N) model of the first K_n columns of every U_n and the leading
    /// K_1 x ... x K_N block of the core (Sec. 3.5; valid because the core is
    /// all-orthogonal and ordered). Throws InvalidArgument unless 1 <= K_n <= R_n.
    TuckerModel truncated(std::span<const std::size_t> ranks) const;

    /// Throws InvalidArgument unless the factors and the core fit together.
    void validate() const;
};

}  // namespace tamr
