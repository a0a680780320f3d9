#include "tamr/tensor/shape.hpp"

#include "tamr/core/error.hpp"

namespace tamr {

Shape::Shape(std::span<const std::size_t> dims) {
    if (dims.size() > kMaxOrder)
        throw InvalidArgument("tensor order " + std::to_string(dims.size()) + " exceeds the maximum " +
                              std::to_string(kMaxOrder));
    order_ = dims.size();
    for (std::size_t n = 0; n < order_; ++n) dims_[n] = dims[n];
}

std::size_t Shape::numel() const { return product(0, order_); }

std::size_t Shape::product(std::size_t first, std::size_t last) const {
    std::size_t p = 1;
    for (std::size_t n = first; n < last && n < order_; ++n) p *= dims_[n];
    return p;
}

std::string Shape::to_string() const {
    std::string s;
    for (std::size_t n = 0; n < order_; ++n) {
        if (n) s += 'x';
        s += std::to_string(dims_[n]);
    }
    return s;
}

}  // namespace tamr
