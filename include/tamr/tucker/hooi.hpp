#pragma once
// The higher-order orthogonal iteration, HOOI or Tucker-ALS (Alg. 2, Alg. 16;
// De Lathauwer et al. 2000b).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "tamr/core/timer.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

enum class Init { random, hosvd };

struct HooiOptions {
    /// Random orthonormal as the thesis does for large data (Sec. 7.2), or the HOSVD.
    Init init = Init::random;
    ModeSolver solver = ModeSolver::eig;
    /// Stop when |fit - previous fit| < tolerance (Alg. 16, line 5) ...
    double tolerance = 1e-4;
    /// ... or after this many iterations (line 6).
    std::size_t max_iterations = 10;
    std::uint64_t seed = 1;
    /// Called after every iteration with its number (1-based) and fit; may be empty.
    std::function<void(std::size_t iteration, double fit)> on_iteration;
};

template <class T>
struct HooiResult {
    TuckerModel<T> model;
    /// fit = 1 - sqrt(||A||^2 - ||B||^2) / ||A|| after each iteration (Eq. D.2).
    std::vector<double> fits;
    /// Seconds per phase: "ttm_critical" (products on the full tensor), "ttm_other", "gram",
    /// "eig" or "unfold" and "svd", "core", "init".
    PhaseTimes times;
};

/// Rank-(R_1, ..., R_N) HOOI of a contiguous tensor. Throws InvalidArgument on bad ranks.
/// Two products per iteration touch the full tensor (A x_1 U_1^T, reused by modes 2..N, and
/// one for mode 1), the rest work on shrunken tensors.
template <class T>
HooiResult<T> hooi(TensorView<const T> a, std::span<const std::size_t> ranks,
                   const HooiOptions& options = {});

/// fit = 1 - sqrt(max(0, ||A||^2 - ||B||^2)) / ||A|| (1 for a zero tensor).
double tucker_fit(double squared_norm_a, double squared_norm_core);

}  // namespace tamr
