#include "tamr/tucker/hooi.hpp"

#include <cmath>

#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/ttm.hpp"

namespace tamr {

double tucker_fit(double squared_norm_a, double squared_norm_core) {
    if (squared_norm_a <= 0) return 1.0;
    const double residual = std::sqrt(std::max(0.0, squared_norm_a - squared_norm_core));
    return 1.0 - residual / std::sqrt(squared_norm_a);
}

namespace {

// a projected on every factor except those in `skip_a` and `skip_b`, cheapest order, into
// `out` (with `scratch` for the intermediate); the buffers are reused across iterations.
template <class T>
void project_except(TensorView<const T> a, const std::vector<Tensor<T>>& factors, std::size_t skip_a,
                    std::size_t skip_b, Tensor<T>& out, Tensor<T>& scratch) {
    std::vector<TensorView<const T>> views(a.order());
    for (std::size_t n = 0; n < a.order(); ++n)
        if (n != skip_a && n != skip_b) views[n] = factors[n].view();
    multi_ttm<T>(a, views, Op::transpose, out, scratch);
}

}  // namespace

template <class T>
HooiResult<T> hooi(TensorView<const T> a, std::span<const std::size_t> ranks,
                   const HooiOptions& options) {
    check_ranks(a.shape(), ranks);
    if (!a.is_contiguous()) throw InvalidArgument("hooi: tensor must be contiguous");
    HooiResult<T> result;
    PhaseTimes& times = result.times;
    const std::size_t order = a.order();
    std::vector<Tensor<T>>& factors = result.model.factors;
    {
        ScopedPhase p(&times, "init");
        if (options.init == Init::hosvd) {
            for (std::size_t n = 0; n < order; ++n)
                factors.push_back(leading_basis(a, n, ranks[n], options.solver, nullptr));
        } else {
            for (std::size_t n = 0; n < order; ++n)
                factors.push_back(random_orthonormal<T>(a.dim(n), ranks[n], options.seed + n));
        }
    }
    const double norm_a2 = squared_norm(a);
    double fit = 0;
    // Work buffers, allocated in the first iteration and reused (no page faults afterwards).
    Tensor<T> projected, scratch, first;
    for (std::size_t iteration = 1; iteration <= std::max<std::size_t>(1, options.max_iterations);
         ++iteration) {
        const double previous_fit = fit;
        // Mode 0: A projected on modes 1..N-1; its first product is on the full tensor.
        {
            ScopedPhase p(&times, "ttm_critical");
            project_except<T>(a, factors, 0, 0, projected, scratch);
        }
        factors[0] = leading_basis<T>(projected.view(), 0, ranks[0], options.solver, &times);
        // Modes 1..N-1 all start from A x_1 U_1^T with the new U_1 (a second full product).
        {
            ScopedPhase p(&times, "ttm_critical");
            Shape shape = a.shape();
            shape[0] = ranks[0];
            first.resize(shape);
            ttm<T>(a, 0, factors[0].view(), Op::transpose, first.view());
        }
        for (std::size_t n = 1; n < order; ++n) {
            {
                ScopedPhase p(&times, "ttm_other");
                project_except<T>(first.view(), factors, 0, n, projected, scratch);
            }
            factors[n] = leading_basis<T>(projected.view(), n, ranks[n], options.solver, &times);
        }
        {
            // Alg. 16, line 13: the core is the last projection times the last factor.
            ScopedPhase p(&times, "core");
            result.model.core =
                ttm<T>(projected.view(), order - 1, factors[order - 1].view(), Op::transpose);
        }
        fit = tucker_fit(norm_a2, squared_norm<T>(result.model.core.view()));
        result.fits.push_back(fit);
        if (options.on_iteration) options.on_iteration(iteration, fit);
        if (iteration > 1 && std::abs(fit - previous_fit) < options.tolerance) break;
    }
    return result;
}

template HooiResult<float> hooi(TensorView<const float>, std::span<const std::size_t>,
                                const HooiOptions&);
template HooiResult<double> hooi(TensorView<const double>, std::span<const std::size_t>,
                                 const HooiOptions&);

}  // namespace tamr
