#pragma once
// Error metrics of a reconstruction against its original (DESIGN.md, "Evaluation"; Sec. 5.2.3).

#include <cstdint>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// Sums over voxel pairs, accumulated in double; add() slab by slab for large volumes.
class ErrorAccumulator {
public:
    ErrorAccumulator() = default;
    /// Also the feature-range RMSE (Sec. 6.2.3): over the voxels whose *reconstruction* lies in
    /// [lo, hi] (a feature's value interval, e.g. enamel in a CT). Throws InvalidArgument if lo > hi.
    ErrorAccumulator(double feature_lo, double feature_hi);
    void add(const float* original, const float* approximation, std::size_t count);
    std::uint64_t count() const { return count_; }
    double rmse() const;
    /// The thesis's SNR: 20 log10(||A||_Fbar / RMSE) with ||A||_Fbar = sqrt(mean(a^2)) (Sec. 5.2.3).
    double snr_db() const;
    /// 20 log10((max - min) / RMSE) over the original's range (SDRBench convention).
    double psnr_db() const;
    double max_error() const { return max_error_; }
    /// ||A - A~||_F / ||A||_F (0 for a zero original).
    double relative_error() const;
    double value_min() const { return min_; }
    double value_max() const { return max_; }
    /// RMSE over the voxels of the feature range (0 when none or no range was given).
    double feature_rmse() const;
    std::uint64_t feature_count() const { return feature_count_; }

private:
    bool feature_ = false;
    double feature_lo_ = 0, feature_hi_ = 0;
    double feature_squared_error_ = 0;
    std::uint64_t feature_count_ = 0;
    std::uint64_t count_ = 0;
    double squared_error_ = 0;
    double squared_signal_ = 0;
    double max_error_ = 0;
    double min_ = 0;
    double max_ = 0;
};

/// The figures of a whole tensor pair (shapes must match; throws InvalidArgument).
ErrorAccumulator compare(TensorView<const float> original, TensorView<const float> approximation);
/// The same with the feature-range RMSE over [feature_lo, feature_hi].
ErrorAccumulator compare(TensorView<const float> original, TensorView<const float> approximation, double feature_lo,
                         double feature_hi);

}  // namespace tamr
