#include "tamr/tucker/tucker_model.hpp"

#include <string>

namespace tamr {

template <class T>
Shape TuckerModel<T>::dims() const {
    std::vector<std::size_t> d(order());
    for (std::size_t n = 0; n < order(); ++n) d[n] = factors[n].dim(0);
    return Shape(d);
}

template <class T>
std::size_t TuckerModel<T>::nnc() const {
    std::size_t count = core.numel();
    for (const auto& u : factors) count += u.numel();
    return count;
}

template <class T>
void TuckerModel<T>::validate() const {
    if (core.order() != factors.size())
        throw InvalidArgument("Tucker model: core of order " + std::to_string(core.order()) +
                              " with " + std::to_string(factors.size()) + " factor matrices");
    for (std::size_t n = 0; n < order(); ++n) {
        if (factors[n].order() != 2 || factors[n].dim(1) != core.dim(n))
            throw InvalidArgument("Tucker model: factor " + std::to_string(n) + " is " +
                                  factors[n].shape().to_string() + ", core rank is " +
                                  std::to_string(core.dim(n)));
    }
}

template <class T>
TuckerModel<T> TuckerModel<T>::truncated(std::span<const std::size_t> ranks) const {
    validate();
    if (ranks.size() != order())
        throw InvalidArgument("truncate: " + std::to_string(ranks.size()) + " ranks for an order-" +
                              std::to_string(order()) + " model");
    for (std::size_t n = 0; n < order(); ++n)
        if (ranks[n] < 1 || ranks[n] > core.dim(n))
            throw InvalidArgument("truncate: rank " + std::to_string(ranks[n]) + " of mode " +
                                  std::to_string(n) + " outside [1, " + std::to_string(core.dim(n)) +
                                  "]");
    TuckerModel out;
    std::vector<std::size_t> origin(order(), 0);
    out.core = Tensor<T>::from(core.view().sub_box(origin, ranks));
    out.factors.resize(order());
    for (std::size_t n = 0; n < order(); ++n) {
        // The first K columns of a column-major matrix are its first I*K elements.
        const std::size_t rows = factors[n].dim(0);
        out.factors[n] = Tensor<T>(Shape{rows, ranks[n]});
        std::copy_n(factors[n].data(), rows * ranks[n], out.factors[n].data());
    }
    return out;
}

template struct TuckerModel<float>;
template struct TuckerModel<double>;

}  // namespace tamr
