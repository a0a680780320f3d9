#include "tamr/tucker/cp_model.hpp"

#include <string>

namespace tamr {

template <class T>
Shape CpModel<T>::dims() const {
    std::vector<std::size_t> d(order());
    for (std::size_t n = 0; n < order(); ++n) d[n] = factors[n].dim(0);
    return Shape(d);
}

template <class T>
std::size_t CpModel<T>::nnc() const {
    std::size_t count = lambda.size();
    for (const auto& u : factors) count += u.numel();
    return count;
}

template <class T>
void CpModel<T>::validate() const {
    for (std::size_t n = 0; n < order(); ++n)
        if (factors[n].order() != 2 || factors[n].dim(1) != rank())
            throw InvalidArgument("CP model: factor " + std::to_string(n) + " is " +
                                  factors[n].shape().to_string() + ", rank is " +
                                  std::to_string(rank()));
}

template struct CpModel<float>;
template struct CpModel<double>;

}  // namespace tamr
