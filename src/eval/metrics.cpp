#include "tamr/eval/metrics.hpp"

#include <cmath>
#include <limits>

#include "tamr/core/error.hpp"

namespace tamr {

void ErrorAccumulator::add(const float* original, const float* approximation, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i) {
        const double a = original[i], d = a - double(approximation[i]);
        squared_error_ += d * d;
        squared_signal_ += a * a;
        max_error_ = std::max(max_error_, std::abs(d));
        if (count_ + i == 0) min_ = max_ = a;
        min_ = std::min(min_, a);
        max_ = std::max(max_, a);
    }
    count_ += count;
}

double ErrorAccumulator::rmse() const { return count_ ? std::sqrt(squared_error_ / double(count_)) : 0.0; }

double ErrorAccumulator::relative_error() const {
    return squared_signal_ > 0 ? std::sqrt(squared_error_ / squared_signal_) : 0.0;
}

double ErrorAccumulator::snr_db() const {
    const double e = rmse();
    if (e == 0) return std::numeric_limits<double>::infinity();
    return 20.0 * std::log10(std::sqrt(squared_signal_ / double(count_)) / e);
}

double ErrorAccumulator::psnr_db() const {
    const double e = rmse();
    if (e == 0) return std::numeric_limits<double>::infinity();
    return 20.0 * std::log10((max_ - min_) / e);
}

ErrorAccumulator compare(TensorView<const float> original, TensorView<const float> approximation) {
    if (!(original.shape() == approximation.shape()))
        throw InvalidArgument("compare: shapes " + original.shape().to_string() + " and " +
                              approximation.shape().to_string() + " differ");
    const Tensor<float> a = original.is_contiguous() ? Tensor<float>() : Tensor<float>::from(original);
    const Tensor<float> b = approximation.is_contiguous() ? Tensor<float>() : Tensor<float>::from(approximation);
    ErrorAccumulator acc;
    acc.add(original.is_contiguous() ? original.data() : a.data(), approximation.is_contiguous() ? approximation.data() : b.data(),
            original.numel());
    return acc;
}

}  // namespace tamr
