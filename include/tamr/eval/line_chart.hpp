#pragma once
// Line charts (rate-distortion curves, Fig. 6.7) as standalone SVG, and grey-scale PNG images of
// slices and projections (libpng) for the evaluation's panels.
#include <filesystem>
#include <string>
#include <vector>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

struct LineSeries {
    std::string name;
    std::vector<double> x, y;  ///< points in the order they are joined
};

struct LineChart {
    std::string title, x_label, y_label;
    bool log_x = false, log_y = false;  ///< logarithmic axes (positive values only)
    std::vector<LineSeries> series;
};

/// Writes `chart` as SVG (temporary name, then renamed). Throws IoError; InvalidArgument for a
/// series whose x and y differ in length or a non-positive value on a log axis.
void write_svg(const LineChart& chart, const std::filesystem::path& path);

/// An 8-bit grey PNG of a 2-D float image (x fastest), `lo` black and `hi` white. Throws IoError.
void write_png(const std::filesystem::path& path, TensorView<const float> image, float lo, float hi);

/// The z-slice `z` of a volume and its maximum-intensity projection along z, as 2-D images.
Tensor<float> volume_slice(TensorView<const float> volume, std::size_t z);
Tensor<float> max_projection(TensorView<const float> volume);

}  // namespace tamr
