#pragma once
// Norms and inner products of tensors, accumulated in double.

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// sum of a(i)^2 over all elements.
template <class T>
double squared_norm(TensorView<const T> a);

/// The Frobenius norm ||a||_F = sqrt(sum a(i)^2) (Eq. 3.1).
template <class T>
double frobenius_norm(TensorView<const T> a);

/// <a, b> = sum a(i) * b(i); shapes must be equal (throws InvalidArgument).
template <class T>
double inner_product(TensorView<const T> a, TensorView<const T> b);

/// ||a - b||_F; shapes must be equal (throws InvalidArgument).
template <class T, class U>
double distance(TensorView<const T> a, TensorView<const U> b);

}  // namespace tamr
