#include "tamr/tensor/norms.hpp"

#include <cmath>
#include <vector>

namespace tamr {

namespace {

template <class T, class U>
void require_same_shape(TensorView<const T> a, TensorView<const U> b, const char* what) {
    if (!(a.shape() == b.shape()))
        throw InvalidArgument(std::string(what) + ": shapes " + a.shape().to_string() + " and " +
                              b.shape().to_string() + " differ");
}

// Calls f(x, y) for corresponding elements of two equally shaped views.
template <class T, class U, class F>
void zip(TensorView<const T> a, TensorView<const U> b, F&& f) {
    if (a.is_contiguous() && b.is_contiguous()) {
        const std::size_t n = a.numel();
        for (std::size_t i = 0; i < n; ++i) f(a.data()[i], b.data()[i]);
        return;
    }
    std::vector<U> staged;
    staged.reserve(b.numel());
    b.for_each([&](const U& y) { staged.push_back(y); });
    std::size_t i = 0;
    a.for_each([&](const T& x) { f(x, staged[i++]); });
}

}  // namespace

template <class T>
double squared_norm(TensorView<const T> a) {
    double sum = 0;
    a.for_each([&](const T& x) { sum += static_cast<double>(x) * static_cast<double>(x); });
    return sum;
}

template <class T>
double frobenius_norm(TensorView<const T> a) {
    return std::sqrt(squared_norm(a));
}

template <class T>
double inner_product(TensorView<const T> a, TensorView<const T> b) {
    require_same_shape(a, b, "inner_product");
    double sum = 0;
    zip(a, b, [&](const T& x, const T& y) { sum += static_cast<double>(x) * static_cast<double>(y); });
    return sum;
}

template <class T, class U>
double distance(TensorView<const T> a, TensorView<const U> b) {
    require_same_shape(a, b, "distance");
    double sum = 0;
    zip(a, b, [&](const T& x, const U& y) {
        const double d = static_cast<double>(x) - static_cast<double>(y);
        sum += d * d;
    });
    return std::sqrt(sum);
}

template double squared_norm(TensorView<const float>);
template double squared_norm(TensorView<const double>);
template double frobenius_norm(TensorView<const float>);
template double frobenius_norm(TensorView<const double>);
template double inner_product(TensorView<const float>, TensorView<const float>);
template double inner_product(TensorView<const double>, TensorView<const double>);
template double distance(TensorView<const float>, TensorView<const float>);
template double distance(TensorView<const double>, TensorView<const double>);
template double distance(TensorView<const float>, TensorView<const double>);
template double distance(TensorView<const double>, TensorView<const float>);

}  // namespace tamr
