#include "tamr/eval/metrics.hpp"

#include <cmath>
#include <limits>

#include "tamr/core/error.hpp"

namespace tamr {

ErrorAccumulator::ErrorAccumulator(double feature_lo, double feature_hi)
    : feature_(true), feature_lo_(feature_lo), feature_hi_(feature_hi) {
    if (!(feature_lo <= feature_hi)) throw InvalidArgument("feature range: lower end above the upper end");
}

void ErrorAccumulator::add(const float* original, const float* approximation, std::size_t count) {
    if (feature_)
        for (std::size_t i = 0; i < count; ++i) {
            const double r = approximation[i];
            if (r < feature_lo_ || r > feature_hi_) continue;
            const double d = double(original[i]) - r;
            feature_squared_error_ += d * d;
            ++feature_count_;
        }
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

double ErrorAccumulator::feature_rmse() const {
    return feature_count_ ? std::sqrt(feature_squared_error_ / double(feature_count_)) : 0.0;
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

namespace {

ErrorAccumulator compare_into(TensorView<const float> original, TensorView<const float> approximation, ErrorAccumulator acc) {
    if (!(original.shape() == approximation.shape()))
        throw InvalidArgument("compare: shapes " + original.shape().to_string() + " and " +
                              approximation.shape().to_string() + " differ");
    const Tensor<float> a = original.is_contiguous() ? Tensor<float>() : Tensor<float>::from(original);
    const Tensor<float> b = approximation.is_contiguous() ? Tensor<float>() : Tensor<float>::from(approximation);
    acc.add(original.is_contiguous() ? original.data() : a.data(), approximation.is_contiguous() ? approximation.data() : b.data(),
            original.numel());
    return acc;
}

}  // namespace

ErrorAccumulator compare(TensorView<const float> original, TensorView<const float> approximation) {
    return compare_into(original, approximation, ErrorAccumulator());
}

ErrorAccumulator compare(TensorView<const float> original, TensorView<const float> approximation, double feature_lo,
                         double feature_hi) {
    return compare_into(original, approximation, ErrorAccumulator(feature_lo, feature_hi));
}

}  // namespace tamr
