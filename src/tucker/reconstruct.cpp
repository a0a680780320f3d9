#include "tamr/tucker/reconstruct.hpp"

#include <string>
#include <vector>

#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/ttm.hpp"

namespace tamr {

template <class T>
Tensor<T> reconstruct(const TuckerModel<T>& model) {
    model.validate();
    std::vector<TensorView<const T>> views;
    for (const auto& u : model.factors) views.push_back(u.view());
    return multi_ttm<T>(model.core.view(), views, Op::none);
}

namespace {

// Eq. 3.21 contracted from the last mode down: `scratch` holds prod R_n values.
template <class T>
T element(const TuckerModel<T>& model, std::span<const std::size_t> index, std::vector<double>& scratch) {
    const std::size_t order = model.order();
    const T* core = model.core.data();
    std::size_t size = model.core.numel();
    scratch.assign(core, core + size);
    for (std::size_t n = order; n-- > 0;) {
        const std::size_t rank = model.core.dim(n);
        const std::size_t lead = size / rank;  // entries of modes < n still open
        const Tensor<T>& u = model.factors[n];
        const std::size_t rows = u.dim(0);
        const T* row = u.data() + index[n];  // U_n(i_n, r) at row[r * rows]
        for (std::size_t l = 0; l < lead; ++l) {
            double sum = 0;
            for (std::size_t r = 0; r < rank; ++r)
                sum += scratch[l + lead * r] * static_cast<double>(row[r * rows]);
            scratch[l] = sum;
        }
        size = lead;
    }
    return static_cast<T>(scratch[0]);
}

template <class T>
void check_index(const TuckerModel<T>& model, std::span<const std::size_t> index) {
    if (index.size() != model.order())
        throw InvalidArgument("reconstruct_element: index of " + std::to_string(index.size()) +
                              " entries for an order-" + std::to_string(model.order()) + " model");
    for (std::size_t n = 0; n < model.order(); ++n)
        if (index[n] >= model.factors[n].dim(0))
            throw InvalidArgument("reconstruct_element: index " + std::to_string(index[n]) +
                                  " of mode " + std::to_string(n) + " outside the dim " +
                                  std::to_string(model.factors[n].dim(0)));
}

// Advances a column-major multi-index; false after the last one.
bool next_index(std::vector<std::size_t>& index, const Shape& shape) {
    for (std::size_t n = 0; n < index.size(); ++n) {
        if (++index[n] < shape[n]) return true;
        index[n] = 0;
    }
    return false;
}

}  // namespace

template <class T>
T reconstruct_element(const TuckerModel<T>& model, std::span<const std::size_t> index) {
    model.validate();
    check_index(model, index);
    std::vector<double> scratch;
    return element(model, index, scratch);
}

template <class T>
Tensor<T> reconstruct_elementwise(const TuckerModel<T>& model) {
    model.validate();
    const Shape dims = model.dims();
    Tensor<T> out(dims);
    if (out.numel() == 0) return out;
    std::vector<std::size_t> index(dims.order(), 0);
    std::vector<double> scratch;
    std::size_t i = 0;
    do {
        out.data()[i++] = element(model, index, scratch);
    } while (next_index(index, dims));
    return out;
}

template <class T>
Tensor<T> reconstruct_progressive(const TuckerModel<T>& model) {
    model.validate();
    const Shape dims = model.dims();
    const std::size_t order = dims.order();
    std::vector<double> sum(dims.numel(), 0.0);
    std::vector<std::size_t> r(order, 0);
    std::vector<std::size_t> i(order, 0);
    const Shape ranks = model.ranks();
    std::size_t c = 0;
    do {
        const double b = static_cast<double>(model.core.data()[c++]);
        if (b == 0) continue;
        // Add b * U_1(:, r_1) o ... o U_N(:, r_N), one element at a time.
        std::fill(i.begin(), i.end(), 0);
        std::size_t e = 0;
        do {
            double v = b;
            for (std::size_t n = 0; n < order; ++n)
                v *= static_cast<double>(model.factors[n](i[n], r[n]));
            sum[e++] += v;
        } while (next_index(i, dims));
    } while (next_index(r, ranks));
    Tensor<T> out(dims);
    for (std::size_t e = 0; e < sum.size(); ++e) out.data()[e] = static_cast<T>(sum[e]);
    return out;
}

template <class T>
Tensor<T> khatri_rao(std::span<const Tensor<T>> factors) {
    if (factors.empty()) return Tensor<T>(Shape{1, 0});
    const std::size_t rank = factors[0].dim(1);
    std::size_t rows = 1;
    for (const auto& u : factors) {
        if (u.order() != 2 || u.dim(1) != rank)
            throw InvalidArgument("khatri_rao: factors must all have " + std::to_string(rank) +
                                  " columns");
        rows *= u.dim(0);
    }
    Tensor<T> out(Shape{rows, rank});
    for (std::size_t r = 0; r < rank; ++r) {
        T* column = out.data() + r * rows;
        column[0] = T(1);
        std::size_t filled = 1;
        // Row index of the first factor fastest: each further factor repeats the block so far.
        for (const auto& u : factors) {
            const std::size_t dim = u.dim(0);
            for (std::size_t i = dim; i-- > 0;) {
                const T scale = u(i, r);
                for (std::size_t j = 0; j < filled; ++j) column[i * filled + j] = column[j] * scale;
            }
            filled *= dim;
        }
    }
    return out;
}

template <class T>
Tensor<T> reconstruct(const CpModel<T>& model) {
    model.validate();
    const Shape dims = model.dims();
    const std::size_t rank = model.rank();
    Tensor<T> out(dims);
    if (model.order() == 0 || rank == 0) return out;
    // A(1) = U_1 diag(lambda) (U_N o ... o U_2)^T, with U_2's rows fastest in the KR product.
    Tensor<T> scaled = model.factors[0];
    for (std::size_t r = 0; r < rank; ++r)
        for (std::size_t i = 0; i < scaled.dim(0); ++i) scaled(i, r) *= model.lambda[r];
    Tensor<T> kr = khatri_rao<T>(std::span(model.factors).subspan(1));
    TensorView<T> out_mat(out.data(), Shape{dims[0], dims.numel() / dims[0]});
    gemm<T>(Op::none, Op::transpose, T(1), scaled.view(), kr.view(), T(0), out_mat);
    return out;
}

template Tensor<float> reconstruct(const TuckerModel<float>&);
template Tensor<double> reconstruct(const TuckerModel<double>&);
template float reconstruct_element(const TuckerModel<float>&, std::span<const std::size_t>);
template double reconstruct_element(const TuckerModel<double>&, std::span<const std::size_t>);
template Tensor<float> reconstruct_elementwise(const TuckerModel<float>&);
template Tensor<double> reconstruct_elementwise(const TuckerModel<double>&);
template Tensor<float> reconstruct_progressive(const TuckerModel<float>&);
template Tensor<double> reconstruct_progressive(const TuckerModel<double>&);
template Tensor<float> khatri_rao(std::span<const Tensor<float>>);
template Tensor<double> khatri_rao(std::span<const Tensor<double>>);
template Tensor<float> reconstruct(const CpModel<float>&);
template Tensor<double> reconstruct(const CpModel<double>&);

}  // namespace tamr
