#include "tamr/tensor/lapack.hpp"

#include <lapacke.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "tamr/tensor/blas.hpp"

namespace tamr {

namespace {

void check_info(lapack_int info, const char* routine) {
    if (info < 0)
        throw InvalidArgument(std::string("LAPACK ") + routine + ": argument " +
                              std::to_string(-info) + " is invalid");
    if (info > 0)
        throw NumericalError(std::string("LAPACK ") + routine + " did not converge (info " +
                             std::to_string(info) + ")");
}

template <class T>
Tensor<T> contiguous_copy(TensorView<const T> a) {
    return Tensor<T>::from(a);
}

}  // namespace

template <class T>
EigenPairs<T> symmetric_eigen_top(TensorView<const T> a, std::size_t count) {
    require_matrix(a, "symmetric_eigen_top");
    const std::size_t n = a.dim(0);
    if (a.dim(1) != n) throw InvalidArgument("symmetric_eigen_top: matrix is not square");
    if (count < 1 || count > n)
        throw InvalidArgument("symmetric_eigen_top: count " + std::to_string(count) +
                              " outside [1, " + std::to_string(n) + "]");
    Tensor<T> work = contiguous_copy(a);
    std::vector<T> w(n);
    const auto ni = static_cast<lapack_int>(n);
    lapack_int info;
    // Many pairs: divide and conquer on all of them (syevd) is faster than syevr's subset
    // (bisection + inverse iteration); few pairs: syevr computes only those. The crossover
    // measured here is near n/8 (docs/decisions.md, "Eigensolver").
    const bool all_pairs = 8 * count >= n;
    Tensor<T> z(Shape{n, all_pairs ? n : count});
    if (all_pairs) {
        if constexpr (std::is_same_v<T, float>)
            info = LAPACKE_ssyevd(LAPACK_COL_MAJOR, 'V', 'U', ni, work.data(), ni, w.data());
        else
            info = LAPACKE_dsyevd(LAPACK_COL_MAJOR, 'V', 'U', ni, work.data(), ni, w.data());
        check_info(info, "syevd");
        // Keep the top `count` (the last columns, ascending order) at the front of w and z.
        std::copy_n(w.data() + (n - count), count, w.data());
        std::copy_n(work.data() + (n - count) * n, count * n, z.data());
    } else {
        std::vector<lapack_int> support(2 * count);
        lapack_int found = 0;
        const auto il = static_cast<lapack_int>(n - count + 1);
        if constexpr (std::is_same_v<T, float>)
            info = LAPACKE_ssyevr(LAPACK_COL_MAJOR, 'V', 'I', 'U', ni, work.data(), ni, 0.f, 0.f, il, ni,
                                  0.f, &found, w.data(), z.data(), ni, support.data());
        else
            info = LAPACKE_dsyevr(LAPACK_COL_MAJOR, 'V', 'I', 'U', ni, work.data(), ni, 0.0, 0.0, il, ni,
                                  0.0, &found, w.data(), z.data(), ni, support.data());
        check_info(info, "syevr");
        if (static_cast<std::size_t>(found) != count)
            throw NumericalError("LAPACK syevr found " + std::to_string(found) + " of " +
                                 std::to_string(count) + " eigenpairs");
    }
    // LAPACK returns ascending order; the leading pairs come first in tamr.
    EigenPairs<T> out;
    out.values.resize(count);
    out.vectors = Tensor<T>(Shape{n, count});
    for (std::size_t j = 0; j < count; ++j) {
        const std::size_t src = count - 1 - j;
        out.values[j] = w[src];
        std::copy_n(z.data() + src * n, n, out.vectors.data() + j * n);
    }
    return out;
}

template <class T>
SingularVectors<T> svd_left(TensorView<const T> a, std::size_t count) {
    require_matrix(a, "svd_left");
    const std::size_t m = a.dim(0), n = a.dim(1), k = std::min(m, n);
    if (count < 1 || count > k)
        throw InvalidArgument("svd_left: count " + std::to_string(count) + " outside [1, " +
                              std::to_string(k) + "]");
    Tensor<T> work = contiguous_copy(a);
    std::vector<T> s(k);
    const auto mi = static_cast<lapack_int>(m), ni = static_cast<lapack_int>(n);
    // jobz 'O': if m >= n, U overwrites the copy and V^T (n x n, small) goes to `other`; if
    // m < n, U (m x m) goes to `other` and V^T overwrites the copy. No second m x n buffer.
    const std::size_t side = m >= n ? n : m;
    Tensor<T> other(Shape{side, side});
    const auto ld = static_cast<lapack_int>(side);
    T* u = m >= n ? nullptr : other.data();
    T* vt = m >= n ? other.data() : nullptr;
    T dummy[1];
    lapack_int info;
    if constexpr (std::is_same_v<T, float>)
        info = LAPACKE_sgesdd(LAPACK_COL_MAJOR, 'O', mi, ni, work.data(), mi, s.data(),
                              u ? u : dummy, m >= n ? 1 : ld, vt ? vt : dummy, m >= n ? ld : 1);
    else
        info = LAPACKE_dgesdd(LAPACK_COL_MAJOR, 'O', mi, ni, work.data(), mi, s.data(),
                              u ? u : dummy, m >= n ? 1 : ld, vt ? vt : dummy, m >= n ? ld : 1);
    check_info(info, "gesdd");
    SingularVectors<T> out;
    out.values.assign(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(count));
    out.left = Tensor<T>(Shape{m, count});
    const T* src = m >= n ? work.data() : other.data();
    std::copy_n(src, m * count, out.left.data());
    return out;
}

template <class T>
Svd<T> svd(TensorView<const T> a) {
    require_matrix(a, "svd");
    const std::size_t m = a.dim(0), n = a.dim(1), k = std::min(m, n);
    Tensor<T> work = contiguous_copy(a);
    Svd<T> out;
    out.u = Tensor<T>(Shape{m, k});
    out.s.resize(k);
    out.vt = Tensor<T>(Shape{k, n});
    if (k == 0) return out;
    const auto mi = static_cast<lapack_int>(m), ni = static_cast<lapack_int>(n),
               ki = static_cast<lapack_int>(k);
    lapack_int info;
    if constexpr (std::is_same_v<T, float>)
        info = LAPACKE_sgesdd(LAPACK_COL_MAJOR, 'S', mi, ni, work.data(), mi, out.s.data(),
                              out.u.data(), mi, out.vt.data(), ki);
    else
        info = LAPACKE_dgesdd(LAPACK_COL_MAJOR, 'S', mi, ni, work.data(), mi, out.s.data(),
                              out.u.data(), mi, out.vt.data(), ki);
    check_info(info, "gesdd");
    return out;
}

template <class T>
Tensor<T> pseudo_inverse(TensorView<const T> a) {
    require_matrix(a, "pseudo_inverse");
    const std::size_t m = a.dim(0), n = a.dim(1), k = std::min(m, n);
    Tensor<T> result(Shape{n, m});
    if (k == 0) return result;
    Svd<T> d = svd(a);
    const T tolerance =
        static_cast<T>(std::max(m, n)) * std::numeric_limits<T>::epsilon() * d.s[0];
    // a+ = V * diag(1/s) * U^T: scale the rows of V^T, then one GEMM.
    for (std::size_t r = 0; r < k; ++r) {
        const T inv = d.s[r] > tolerance ? T(1) / d.s[r] : T(0);
        for (std::size_t j = 0; j < n; ++j) d.vt(r, j) *= inv;
    }
    gemm<T>(Op::transpose, Op::transpose, T(1), d.vt.view(), d.u.view(), T(0), result.view());
    return result;
}

template <class T>
Tensor<T> random_orthonormal(std::size_t m, std::size_t r, std::uint64_t seed) {
    if (r < 1 || r > m)
        throw InvalidArgument("random_orthonormal: " + std::to_string(r) +
                              " columns need 1 <= columns <= rows " + std::to_string(m));
    std::mt19937_64 engine(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    Tensor<T> q(Shape{m, r});
    for (auto& x : q.values()) x = static_cast<T>(normal(engine));
    std::vector<T> tau(r);
    const auto mi = static_cast<lapack_int>(m), ri = static_cast<lapack_int>(r);
    lapack_int info;
    if constexpr (std::is_same_v<T, float>) {
        info = LAPACKE_sgeqrf(LAPACK_COL_MAJOR, mi, ri, q.data(), mi, tau.data());
        check_info(info, "geqrf");
        info = LAPACKE_sorgqr(LAPACK_COL_MAJOR, mi, ri, ri, q.data(), mi, tau.data());
    } else {
        info = LAPACKE_dgeqrf(LAPACK_COL_MAJOR, mi, ri, q.data(), mi, tau.data());
        check_info(info, "geqrf");
        info = LAPACKE_dorgqr(LAPACK_COL_MAJOR, mi, ri, ri, q.data(), mi, tau.data());
    }
    check_info(info, "orgqr");
    return q;
}

template EigenPairs<float> symmetric_eigen_top(TensorView<const float>, std::size_t);
template SingularVectors<float> svd_left(TensorView<const float>, std::size_t);
template Svd<float> svd(TensorView<const float>);
template Tensor<float> pseudo_inverse(TensorView<const float>);
template Tensor<float> random_orthonormal<float>(std::size_t, std::size_t, std::uint64_t);
template EigenPairs<double> symmetric_eigen_top(TensorView<const double>, std::size_t);
template SingularVectors<double> svd_left(TensorView<const double>, std::size_t);
template Svd<double> svd(TensorView<const double>);
template Tensor<double> pseudo_inverse(TensorView<const double>);
template Tensor<double> random_orthonormal<double>(std::size_t, std::size_t, std::uint64_t);

}  // namespace tamr
