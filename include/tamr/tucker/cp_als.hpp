#pragma once
// CP-ALS / the higher-order power method HOPM (Alg. 17; De Lathauwer et al. 2000b,
// Kolda & Bader 2009).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "tamr/core/timer.hpp"
#include "tamr/tucker/cp_model.hpp"
#include "tamr/tucker/hooi.hpp"

namespace tamr {

struct CpOptions {
    Init init = Init::random;
    double tolerance = 1e-4;
    /// The thesis uses 50-100 (Alg. 17, line 6).
    std::size_t max_iterations = 100;
    std::uint64_t seed = 1;
    std::function<void(std::size_t iteration, double fit)> on_iteration;
};

template <class T>
struct CpResult {
    CpModel<T> model;
    std::vector<double> fits;
    /// "mttkrp", "solve", "init".
    PhaseTimes times;
};

/// Rank-R CP-ALS of a contiguous tensor: per mode U_n = A(n) (KR of the others) V^+ with V the
/// Hadamard product of the other Gram matrices, columns normalized into lambda; fit from
/// ||A||^2 + ||K||^2 - 2<A, K> without reconstructing (Bader & Kolda). Sorted by lambda,
/// lambda >= 0. Throws InvalidArgument if rank is 0.
template <class T>
CpResult<T> cp_als(TensorView<const T> a, std::size_t rank, const CpOptions& options = {});

/// The matricized tensor times Khatri-Rao product A(n) (U_N o ... o U_{n+1} o U_{n-1} o ... o U_1),
/// I_n x R, by one GEMM over A without forming A(n). factors[n] is not used.
template <class T>
Tensor<T> mttkrp(TensorView<const T> a, std::span<const Tensor<T>> factors, std::size_t mode);

}  // namespace tamr
