#pragma once
// Dense tensors of runtime order and dims over float or double (Sec. 3.2; the thesis's vmmlib
// tensor3/tensor4 with compile-time sizes, made runtime).
//
// TensorView<T> is a non-owning, possibly strided window on memory somebody else owns (a
// Tensor, a mapped file, a sub-box); TensorView<const T> is its read-only form. Tensor<T> owns
// contiguous column-major storage. Element (i0, i1, ...) of a view lives at
// data() + i0*stride(0) + i1*stride(1) + ...; a contiguous view has stride(0) = 1 and
// stride(n) = stride(n-1)*dim(n-1). A matrix is an order-2 tensor (rows = dim(0)).

#include <algorithm>
#include <array>
#include <cassert>
#include <cstddef>
#include <memory>
#include <span>
#include <utility>
#include <type_traits>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/tensor/shape.hpp"

namespace tamr {

using Index = std::array<std::size_t, kMaxOrder>;

template <class T>
class TensorView {
public:
    using value_type = std::remove_const_t<T>;

    TensorView() = default;
    /// A contiguous column-major view of `data`, which must hold shape.numel() elements and
    /// outlive the view.
    TensorView(T* data, const Shape& shape) : data_(data), shape_(shape) {
        std::size_t s = 1;
        for (std::size_t n = 0; n < shape.order(); ++n) {
            strides_[n] = s;
            s *= shape[n];
        }
    }
    /// A strided view; strides in elements.
    TensorView(T* data, const Shape& shape, std::span<const std::size_t> strides)
        : data_(data), shape_(shape) {
        assert(strides.size() == shape.order());
        std::copy(strides.begin(), strides.end(), strides_.begin());
    }
    /// A read-only view of a writable one.
    template <class U, class = std::enable_if_t<std::is_same_v<const U, T> && !std::is_same_v<U, T>>>
    TensorView(const TensorView<U>& other)  // NOLINT(google-explicit-constructor): const view
        : data_(other.data()), shape_(other.shape()) {
        for (std::size_t n = 0; n < shape_.order(); ++n) strides_[n] = other.stride(n);
    }

    T* data() const { return data_; }
    const Shape& shape() const { return shape_; }
    std::size_t order() const { return shape_.order(); }
    std::size_t dim(std::size_t mode) const { return shape_[mode]; }
    std::size_t numel() const { return shape_.numel(); }
    std::size_t stride(std::size_t mode) const {
        assert(mode < order());
        return strides_[mode];
    }
    bool empty() const { return numel() == 0; }

    /// True if the elements are dense column-major with no gaps (the layout BLAS needs).
    bool is_contiguous() const {
        std::size_t s = 1;
        for (std::size_t n = 0; n < order(); ++n) {
            if (shape_[n] != 1 && strides_[n] != s) return false;
            s *= shape_[n];
        }
        return true;
    }

    /// Element access; the number of indices must equal the order.
    template <class... I>
    T& operator()(I... index) const {
        static_assert(sizeof...(I) >= 1 && sizeof...(I) <= kMaxOrder);
        assert(sizeof...(I) == order());
        const std::size_t idx[] = {static_cast<std::size_t>(index)...};
        std::size_t offset = 0;
        for (std::size_t n = 0; n < sizeof...(I); ++n) {
            assert(idx[n] < shape_[n]);
            offset += idx[n] * strides_[n];
        }
        return data_[offset];
    }
    /// Element access by an index of order() entries.
    T& at(std::span<const std::size_t> index) const {
        assert(index.size() == order());
        std::size_t offset = 0;
        for (std::size_t n = 0; n < order(); ++n) {
            assert(index[n] < shape_[n]);
            offset += index[n] * strides_[n];
        }
        return data_[offset];
    }

    /// The box [begin, begin + extent) of this view, sharing its memory.
    /// Throws InvalidArgument if the box leaves the tensor.
    TensorView sub_box(std::span<const std::size_t> begin, std::span<const std::size_t> extent) const {
        if (begin.size() != order() || extent.size() != order())
            throw InvalidArgument("sub_box: box order does not match the tensor order " +
                                  std::to_string(order()));
        std::size_t offset = 0;
        Shape box = shape_;
        for (std::size_t n = 0; n < order(); ++n) {
            if (begin[n] + extent[n] > shape_[n])
                throw InvalidArgument("sub_box: mode " + std::to_string(n) + " range [" +
                                      std::to_string(begin[n]) + ", " +
                                      std::to_string(begin[n] + extent[n]) + ") exceeds dim " +
                                      std::to_string(shape_[n]));
            offset += begin[n] * strides_[n];
            box[n] = extent[n];
        }
        return TensorView(data_ + offset, box, std::span(strides_.data(), order()));
    }

    /// Calls f(element) for every element, in column-major order.
    template <class F>
    void for_each(F&& f) const {
        if (empty()) return;
        if (is_contiguous()) {
            const std::size_t count = numel();
            for (std::size_t i = 0; i < count; ++i) f(data_[i]);
            return;
        }
        // Walk the first mode as the inner loop, the rest by an odometer over the others.
        Index index{};
        const std::size_t inner = order() ? shape_[0] : 1;
        const std::size_t inner_stride = order() ? strides_[0] : 1;
        for (;;) {
            std::size_t offset = 0;
            for (std::size_t n = 1; n < order(); ++n) offset += index[n] * strides_[n];
            for (std::size_t i = 0; i < inner; ++i) f(data_[offset + i * inner_stride]);
            std::size_t n = 1;
            for (; n < order(); ++n) {
                if (++index[n] < shape_[n]) break;
                index[n] = 0;
            }
            if (n >= order()) return;
        }
    }

    void fill(value_type value) const {
        static_assert(!std::is_const_v<T>, "fill needs a writable view");
        for_each([value](T& x) { x = value; });
    }

private:
    T* data_ = nullptr;
    Shape shape_;
    std::array<std::size_t, kMaxOrder> strides_{};
};

/// Copies (and converts) every element of `from` into `to`; the shapes must be equal.
/// Throws InvalidArgument otherwise.
template <class To, class From>
void copy(TensorView<const From> from, TensorView<To> to) {
    if (!(from.shape() == to.shape()))
        throw InvalidArgument("copy: shape " + from.shape().to_string() + " does not match " +
                              to.shape().to_string());
    if (from.is_contiguous() && to.is_contiguous()) {
        const std::size_t count = from.numel();
        const From* src = from.data();
        To* dst = to.data();
        for (std::size_t i = 0; i < count; ++i) dst[i] = static_cast<To>(src[i]);
        return;
    }
    // Both walked in the same column-major order.
    std::vector<To> staged;
    staged.reserve(from.numel());
    from.for_each([&](const From& x) { staged.push_back(static_cast<To>(x)); });
    std::size_t i = 0;
    to.for_each([&](To& y) { y = staged[i++]; });
}

/// Tag for a Tensor whose elements are left uninitialized (outputs that are about to be
/// overwritten: no pass that writes zeros first).
struct Uninitialized {};
inline constexpr Uninitialized uninitialized{};

namespace detail {
// An allocator whose value-less construct() default-initializes, so vector<T>(n) of a scalar
// leaves the memory as it is instead of zeroing it.
template <class T>
struct DefaultInitAllocator : std::allocator<T> {
    template <class U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    using std::allocator<T>::allocator;
    template <class U>
    void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
        ::new (static_cast<void*>(p)) U;
    }
    template <class U, class... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};
}  // namespace detail

template <class T>
class Tensor {
public:
    using value_type = T;
    static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>,
                  "tamr tensors hold float or double");

    Tensor() = default;
    /// A zero-filled tensor of the given dims.
    explicit Tensor(const Shape& shape) : shape_(shape), data_(shape.numel(), T(0)) {}
    /// A tensor whose elements are unspecified until written.
    Tensor(const Shape& shape, Uninitialized) : shape_(shape), data_(shape.numel()) {}
    Tensor(std::initializer_list<std::size_t> dims) : Tensor(Shape(dims)) {}
    /// An owning copy (converted) of any view.
    template <class U>
    static Tensor from(TensorView<U> view) {
        using V = std::remove_const_t<U>;
        Tensor t(view.shape(), uninitialized);
        copy<T, V>(TensorView<const V>(view), t.view());
        return t;
    }

    const Shape& shape() const { return shape_; }
    std::size_t order() const { return shape_.order(); }
    std::size_t dim(std::size_t mode) const { return shape_[mode]; }
    std::size_t numel() const { return data_.size(); }
    bool empty() const { return data_.empty(); }

    T* data() { return data_.data(); }
    const T* data() const { return data_.data(); }
    std::span<T> values() { return data_; }
    std::span<const T> values() const { return data_; }

    TensorView<T> view() { return TensorView<T>(data_.data(), shape_); }
    TensorView<const T> view() const { return TensorView<const T>(data_.data(), shape_); }
    operator TensorView<T>() { return view(); }                // NOLINT(google-explicit-constructor)
    operator TensorView<const T>() const { return view(); }    // NOLINT(google-explicit-constructor)

    template <class... I>
    T& operator()(I... index) {
        return view()(index...);
    }
    template <class... I>
    const T& operator()(I... index) const {
        return view()(index...);
    }

    void fill(T value) { std::fill(data_.begin(), data_.end(), value); }

    /// Same elements, new dims of equal element count (column-major order is kept).
    /// Throws InvalidArgument if the counts differ.
    void reshape(const Shape& shape) {
        if (shape.numel() != data_.size())
            throw InvalidArgument("reshape: " + shape_.to_string() + " to " + shape.to_string() +
                                  " changes the element count");
        shape_ = shape;
    }

    /// Resizes to `shape`, keeping capacity; contents become unspecified.
    void resize(const Shape& shape) {
        data_.resize(shape.numel());
        shape_ = shape;
    }

private:
    Shape shape_;
    std::vector<T, detail::DefaultInitAllocator<T>> data_;
};

}  // namespace tamr
