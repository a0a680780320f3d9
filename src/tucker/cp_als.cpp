#include "tamr/tucker/cp_als.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>
#include <string>

#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {

template <class T>
Tensor<T> mttkrp(TensorView<const T> a, std::span<const Tensor<T>> factors, std::size_t mode) {
    if (factors.size() != a.order() || mode >= a.order())
        throw InvalidArgument("mttkrp: factors do not match the tensor order");
    if (!a.is_contiguous()) throw InvalidArgument("mttkrp: tensor must be contiguous");
    const std::size_t rank = factors[mode == 0 ? std::min<std::size_t>(1, a.order() - 1) : 0].dim(1);
    const std::size_t lead = a.shape().product(0, mode);
    const std::size_t dim = a.dim(mode);
    const std::size_t trail = a.shape().product(mode + 1, a.order());
    Tensor<T> out(Shape{dim, rank});
    if (lead == 1) {
        // Mode 0: A(0) is the I x T matrix itself.
        Tensor<T> right = khatri_rao<T>(factors.subspan(1));
        gemm<T>(Op::none, Op::none, T(1), TensorView<const T>(a.data(), Shape{dim, trail}),
                right.view(), T(0), out.view());
        return out;
    }
    // Y((i, t), r) = sum_l A(l, i, t) KR_left(l, r): one GEMM over A seen as L x (I T).
    Tensor<T> left = khatri_rao<T>(factors.subspan(0, mode));
    Tensor<T> y(Shape{dim * trail, rank}, uninitialized);
    gemm<T>(Op::transpose, Op::none, T(1), TensorView<const T>(a.data(), Shape{lead, dim * trail}),
            left.view(), T(0), y.view());
    if (trail == 1) return y;
    Tensor<T> right = khatri_rao<T>(factors.subspan(mode + 1));
    for (std::size_t r = 0; r < rank; ++r)
        for (std::size_t t = 0; t < trail; ++t) {
            const T w = right(t, r);
            const T* src = y.data() + r * dim * trail + t * dim;
            T* dst = out.data() + r * dim;
            for (std::size_t i = 0; i < dim; ++i) dst[i] += w * src[i];
        }
    return out;
}

namespace {

// Hadamard product of the Gram matrices U_m^T U_m of every mode but `skip` (R x R).
template <class T>
Tensor<T> hadamard_of_grams(const std::vector<Tensor<T>>& grams, std::size_t skip) {
    const std::size_t rank = grams[0].dim(0);
    Tensor<T> v(Shape{rank, rank});
    v.fill(T(1));
    for (std::size_t m = 0; m < grams.size(); ++m) {
        if (m == skip) continue;
        for (std::size_t i = 0; i < rank * rank; ++i) v.data()[i] *= grams[m].data()[i];
    }
    return v;
}

template <class T>
Tensor<T> gram_of(const Tensor<T>& u) {
    Tensor<T> g(Shape{u.dim(1), u.dim(1)});
    syrk<T>(Op::transpose, T(1), u.view(), T(0), g.view());
    return g;
}

}  // namespace

template <class T>
CpResult<T> cp_als(TensorView<const T> a, std::size_t rank, const CpOptions& options) {
    if (rank == 0) throw InvalidArgument("CP rank must be at least 1");
    if (!a.is_contiguous()) throw InvalidArgument("cp_als: tensor must be contiguous");
    if (a.numel() == 0) throw InvalidArgument("cp_als: empty tensor");
    const std::size_t order = a.order();
    CpResult<T> result;
    PhaseTimes& times = result.times;
    CpModel<T>& model = result.model;
    model.lambda.assign(rank, T(1));
    {
        ScopedPhase p(&times, "init");
        std::mt19937_64 engine(options.seed);
        std::normal_distribution<double> normal(0.0, 1.0);
        for (std::size_t n = 0; n < order; ++n) {
            Tensor<T> u(Shape{a.dim(n), rank});
            for (auto& x : u.values()) x = static_cast<T>(normal(engine));
            if (options.init == Init::hosvd) {
                // Leading left singular vectors where the mode has enough of them.
                const std::size_t k = std::min(rank, a.dim(n));
                Tensor<T> basis = leading_basis<T>(a, n, k, ModeSolver::eig, nullptr);
                std::copy_n(basis.data(), basis.numel(), u.data());
            }
            model.factors.push_back(std::move(u));
        }
    }
    std::vector<Tensor<T>> grams;
    for (const auto& u : model.factors) grams.push_back(gram_of(u));
    const double norm_a2 = squared_norm(a);
    double fit = 0;
    for (std::size_t iteration = 1; iteration <= std::max<std::size_t>(1, options.max_iterations);
         ++iteration) {
        const double previous_fit = fit;
        Tensor<T> m;
        for (std::size_t n = 0; n < order; ++n) {
            {
                ScopedPhase p(&times, "mttkrp");
                m = mttkrp<T>(a, model.factors, n);
            }
            ScopedPhase p(&times, "solve");
            // Alg. 17, line 11: U_n = A(n) (KR) V^+.
            Tensor<T> v_inv = pseudo_inverse<T>(hadamard_of_grams(grams, n).view());
            Tensor<T>& u = model.factors[n];
            gemm<T>(Op::none, Op::none, T(1), m.view(), v_inv.view(), T(0), u.view());
            // Line 12: normalize the columns; their norms become lambda.
            for (std::size_t r = 0; r < rank; ++r) {
                double norm2 = 0;
                for (std::size_t i = 0; i < u.dim(0); ++i) norm2 += double(u(i, r)) * double(u(i, r));
                const double norm = std::sqrt(norm2);
                model.lambda[r] = static_cast<T>(norm);
                if (norm > 0)
                    for (std::size_t i = 0; i < u.dim(0); ++i) u(i, r) = static_cast<T>(u(i, r) / norm);
            }
            grams[n] = gram_of(u);
        }
        // ||A - K||^2 = ||A||^2 + ||K||^2 - 2 <A, K>, with <A, K> = sum_r lambda_r (U_N^T M)_rr
        // from the last MTTKRP, and ||K||^2 = lambda^T (*_m U_m^T U_m) lambda.
        const Tensor<T>& last = model.factors[order - 1];
        double inner = 0;
        for (std::size_t r = 0; r < rank; ++r) {
            double dot = 0;
            for (std::size_t i = 0; i < last.dim(0); ++i) dot += double(last(i, r)) * double(m(i, r));
            inner += double(model.lambda[r]) * dot;
        }
        Tensor<T> all = hadamard_of_grams(grams, order);
        double norm_k2 = 0;
        for (std::size_t i = 0; i < rank; ++i)
            for (std::size_t j = 0; j < rank; ++j)
                norm_k2 += double(model.lambda[i]) * double(all(i, j)) * double(model.lambda[j]);
        const double residual = std::sqrt(std::max(0.0, norm_a2 + norm_k2 - 2 * inner));
        fit = norm_a2 > 0 ? 1.0 - residual / std::sqrt(norm_a2) : 1.0;
        result.fits.push_back(fit);
        if (options.on_iteration) options.on_iteration(iteration, fit);
        if (iteration > 1 && std::abs(fit - previous_fit) < options.tolerance) break;
    }
    // Alg. 17, line 18: sort by weight, descending.
    std::vector<std::size_t> perm(rank);
    std::iota(perm.begin(), perm.end(), 0);
    std::stable_sort(perm.begin(), perm.end(),
                     [&](std::size_t x, std::size_t y) { return model.lambda[x] > model.lambda[y]; });
    CpModel<T> sorted;
    for (std::size_t r : perm) sorted.lambda.push_back(model.lambda[r]);
    for (const auto& u : model.factors) {
        Tensor<T> s(u.shape());
        for (std::size_t k = 0; k < rank; ++k)
            std::copy_n(u.data() + perm[k] * u.dim(0), u.dim(0), s.data() + k * u.dim(0));
        sorted.factors.push_back(std::move(s));
    }
    result.model = std::move(sorted);
    return result;
}

template Tensor<float> mttkrp(TensorView<const float>, std::span<const Tensor<float>>, std::size_t);
template Tensor<double> mttkrp(TensorView<const double>, std::span<const Tensor<double>>, std::size_t);
template CpResult<float> cp_als(TensorView<const float>, std::size_t, const CpOptions&);
template CpResult<double> cp_als(TensorView<const double>, std::size_t, const CpOptions&);

}  // namespace tamr
