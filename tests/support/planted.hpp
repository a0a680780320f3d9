#pragma once
// Test inputs of known structure, deterministic by seed.

#include <random>
#include <vector>

#include "tamr/tensor/lapack.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr::test {

template <class T>
Tensor<T> random_tensor(const Shape& shape, std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    Tensor<T> t(shape);
    for (auto& x : t.values()) x = static_cast<T>(normal(engine));
    return t;
}

/// A Tucker model with random orthonormal factors and a random core whose mode-n singular
/// values fall off, so the multilinear rank is exactly `ranks` with a clear gap.
template <class T>
TuckerModel<T> planted_model(const Shape& dims, const std::vector<std::size_t>& ranks, std::uint64_t seed) {
    TuckerModel<T> m;
    m.core = random_tensor<T>(Shape(ranks), seed);
    // Scale so that leading core entries dominate (a decaying spectrum in every mode).
    std::vector<std::size_t> index(ranks.size(), 0);
    for (std::size_t i = 0; i < m.core.numel(); ++i) {
        std::size_t rest = i;
        double scale = 1;
        for (std::size_t n = 0; n < ranks.size(); ++n) {
            scale *= 1.0 / (1.0 + 0.5 * static_cast<double>(rest % ranks[n]));
            rest /= ranks[n];
        }
        m.core.data()[i] = static_cast<T>(m.core.data()[i] * (scale + 0.2));
    }
    for (std::size_t n = 0; n < dims.order(); ++n)
        m.factors.push_back(random_orthonormal<T>(dims[n], ranks[n], seed * 31 + n + 1));
    return m;
}

template <class T>
Tensor<T> planted_tensor(const Shape& dims, const std::vector<std::size_t>& ranks, std::uint64_t seed) {
    return reconstruct(planted_model<T>(dims, ranks, seed));
}

template <class T>
double max_abs_difference(TensorView<const T> a, TensorView<const T> b) {
    double worst = 0;
    std::vector<T> va, vb;
    a.for_each([&](const T& x) { va.push_back(x); });
    b.for_each([&](const T& x) { vb.push_back(x); });
    for (std::size_t i = 0; i < va.size(); ++i) worst = std::max(worst, std::abs(double(va[i]) - double(vb[i])));
    return worst;
}

/// max |Q^T Q - I|.
template <class T>
double orthonormality_error(const Tensor<T>& q) {
    double worst = 0;
    for (std::size_t i = 0; i < q.dim(1); ++i)
        for (std::size_t j = 0; j < q.dim(1); ++j) {
            double dot = 0;
            for (std::size_t r = 0; r < q.dim(0); ++r) dot += double(q(r, i)) * double(q(r, j));
            worst = std::max(worst, std::abs(dot - (i == j ? 1.0 : 0.0)));
        }
    return worst;
}

/// Tolerance scaled to the precision of T.
template <class T>
constexpr double tolerance(double for_double, double for_float) {
    return std::is_same_v<T, double> ? for_double : for_float;
}

}  // namespace tamr::test
