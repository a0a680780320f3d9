#include "tamr/tucker/hosvd.hpp"

#include <cmath>
#include <string>

#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tensor/unfolding.hpp"

namespace tamr {

void check_ranks(const Shape& dims, std::span<const std::size_t> ranks) {
    if (ranks.size() != dims.order())
        throw InvalidArgument(std::to_string(ranks.size()) + " ranks given for an order-" +
                              std::to_string(dims.order()) + " tensor of dims " + dims.to_string());
    for (std::size_t n = 0; n < dims.order(); ++n)
        if (ranks[n] < 1 || ranks[n] > dims[n])
            throw InvalidArgument("rank " + std::to_string(ranks[n]) + " of mode " +
                                  std::to_string(n + 1) + " outside [1, " + std::to_string(dims[n]) +
                                  "] (the dim of that mode)");
}

namespace {

template <class T>
Tensor<T> to_type(const Tensor<double>& m) {
    if constexpr (std::is_same_v<T, double>)
        return m;
    else
        return Tensor<T>::from(m.view());
}

template <class T>
std::vector<TensorView<const T>> views_of(std::span<const Tensor<T>> factors) {
    std::vector<TensorView<const T>> views;
    for (const auto& u : factors) views.push_back(u.view());
    return views;
}

}  // namespace

template <class T>
Tensor<T> leading_basis(TensorView<const T> a, std::size_t mode, std::size_t rank, ModeSolver solver,
                        PhaseTimes* times) {
    if (mode >= a.order()) throw InvalidArgument("leading_basis: mode out of range");
    if (solver == ModeSolver::svd) {
        Tensor<T> unfolded;
        {
            ScopedPhase p(times, "unfold");
            unfolded = unfold(a, mode);
        }
        const std::size_t k = std::min(unfolded.dim(0), unfolded.dim(1));
        if (rank > k) {
            // Fewer columns than the rank (tiny tensors): take all singular vectors and complete
            // with the eigenvectors of the Gram matrix, whose tail is the null space.
            return leading_basis(a, mode, rank, ModeSolver::eig, times);
        }
        ScopedPhase p(times, "svd");
        return std::move(svd_left<T>(unfolded.view(), rank).left);
    }
    Tensor<double> g;
    {
        ScopedPhase p(times, "gram");
        g = gram(a, mode);
    }
    ScopedPhase p(times, "eig");
    return to_type<T>(symmetric_eigen_top<double>(g.view(), rank).vectors);
}

template <class T>
Tensor<T> core_from_orthonormal(TensorView<const T> a, std::span<const Tensor<T>> factors) {
    const auto views = views_of(factors);
    return multi_ttm<T>(a, views, Op::transpose);
}

template <class T>
Tensor<T> core_from_pseudo_inverse(TensorView<const T> a, std::span<const Tensor<T>> factors) {
    std::vector<Tensor<T>> inverses;
    for (const auto& u : factors) inverses.push_back(pseudo_inverse<T>(u.view()));
    const auto views = views_of<T>(inverses);
    return multi_ttm<T>(a, views, Op::none);
}

template <class T>
TuckerModel<T> hosvd(TensorView<const T> a, std::span<const std::size_t> ranks, ModeSolver solver,
                     PhaseTimes* times) {
    check_ranks(a.shape(), ranks);
    TuckerModel<T> model;
    for (std::size_t n = 0; n < a.order(); ++n)
        model.factors.push_back(leading_basis(a, n, ranks[n], solver, times));
    ScopedPhase p(times, "core");
    model.core = core_from_orthonormal<T>(a, model.factors);
    return model;
}

template <class T>
TuckerModel<T> st_hosvd(TensorView<const T> a, std::span<const std::size_t> ranks, ModeSolver solver,
                        PhaseTimes* times) {
    check_ranks(a.shape(), ranks);
    TuckerModel<T> model;
    Tensor<T> current = Tensor<T>::from(a);
    for (std::size_t n = 0; n < a.order(); ++n) {
        model.factors.push_back(leading_basis<T>(current.view(), n, ranks[n], solver, times));
        ScopedPhase p(times, "ttm");
        current = ttm<T>(current.view(), n, model.factors.back().view(), Op::transpose);
    }
    model.core = std::move(current);
    return model;
}

template <class T>
TuckerModel<T> st_hosvd_for_error(TensorView<const T> a, double relative_error, PhaseTimes* times) {
    if (!(relative_error > 0 && relative_error < 1))
        throw InvalidArgument("relative error target " + std::to_string(relative_error) +
                              " outside (0, 1)");
    const double budget =
        relative_error * relative_error * squared_norm(a) / static_cast<double>(a.order());
    TuckerModel<T> model;
    Tensor<T> current = Tensor<T>::from(a);
    for (std::size_t n = 0; n < a.order(); ++n) {
        Tensor<double> g;
        {
            ScopedPhase p(times, "gram");
            g = gram<T>(current.view(), n);
        }
        const std::size_t dim = g.dim(0);
        EigenPairs<double> eig;
        {
            ScopedPhase p(times, "eig");
            eig = symmetric_eigen_top<double>(g.view(), dim);
        }
        // Smallest rank whose discarded tail sum_{i >= rank} lambda_i fits the budget.
        std::size_t rank = dim;
        double tail = 0;
        while (rank > 1 && tail + std::max(0.0, eig.values[rank - 1]) <= budget) {
            tail += std::max(0.0, eig.values[rank - 1]);
            --rank;
        }
        Tensor<double> basis(Shape{dim, rank});
        std::copy_n(eig.vectors.data(), dim * rank, basis.data());
        model.factors.push_back(to_type<T>(basis));
        ScopedPhase p(times, "ttm");
        current = ttm<T>(current.view(), n, model.factors.back().view(), Op::transpose);
    }
    model.core = std::move(current);
    return model;
}

template Tensor<float> leading_basis(TensorView<const float>, std::size_t, std::size_t, ModeSolver,
                                     PhaseTimes*);
template Tensor<double> leading_basis(TensorView<const double>, std::size_t, std::size_t,
                                      ModeSolver, PhaseTimes*);
template Tensor<float> core_from_orthonormal(TensorView<const float>, std::span<const Tensor<float>>);
template Tensor<double> core_from_orthonormal(TensorView<const double>,
                                              std::span<const Tensor<double>>);
template Tensor<float> core_from_pseudo_inverse(TensorView<const float>,
                                                std::span<const Tensor<float>>);
template Tensor<double> core_from_pseudo_inverse(TensorView<const double>,
                                                 std::span<const Tensor<double>>);
template TuckerModel<float> hosvd(TensorView<const float>, std::span<const std::size_t>, ModeSolver,
                                  PhaseTimes*);
template TuckerModel<double> hosvd(TensorView<const double>, std::span<const std::size_t>,
                                   ModeSolver, PhaseTimes*);
template TuckerModel<float> st_hosvd(TensorView<const float>, std::span<const std::size_t>,
                                     ModeSolver, PhaseTimes*);
template TuckerModel<double> st_hosvd(TensorView<const double>, std::span<const std::size_t>,
                                      ModeSolver, PhaseTimes*);
template TuckerModel<float> st_hosvd_for_error(TensorView<const float>, double, PhaseTimes*);
template TuckerModel<double> st_hosvd_for_error(TensorView<const double>, double, PhaseTimes*);

}  // namespace tamr
