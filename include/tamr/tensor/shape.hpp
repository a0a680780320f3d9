#pragma once
// The dims of a dense tensor of runtime order (1 to kMaxOrder modes).
// Mode n (0-based here; the thesis counts from 1) has dim(n) entries. Column-major: the first
// index varies fastest, as in raw volume files (DESIGN.md, "Conventions").

#include <array>
#include <cassert>
#include <cstddef>
#include <initializer_list>
#include <span>
#include <string>

namespace tamr {

inline constexpr std::size_t kMaxOrder = 8;

class Shape {
public:
    Shape() = default;
    Shape(std::initializer_list<std::size_t> dims) : Shape(std::span(dims.begin(), dims.size())) {}
    /// Throws InvalidArgument if dims has more than kMaxOrder entries.
    explicit Shape(std::span<const std::size_t> dims);

    std::size_t order() const { return order_; }
    std::size_t operator[](std::size_t mode) const {
        assert(mode < order_);
        return dims_[mode];
    }
    std::size_t& operator[](std::size_t mode) {
        assert(mode < order_);
        return dims_[mode];
    }
    /// Number of elements, the product of the dims (1 for order 0).
    std::size_t numel() const;
    /// Product of the dims of modes [first, last).
    std::size_t product(std::size_t first, std::size_t last) const;
    std::span<const std::size_t> dims() const { return {dims_.data(), order_}; }

    /// "64x64x32"
    std::string to_string() const;

    friend bool operator==(const Shape& a, const Shape& b) {
        if (a.order_ != b.order_) return false;
        for (std::size_t n = 0; n < a.order_; ++n)
            if (a.dims_[n] != b.dims_[n]) return false;
        return true;
    }

private:
    std::array<std::size_t, kMaxOrder> dims_{};
    std::size_t order_ = 0;
};

}  // namespace tamr
