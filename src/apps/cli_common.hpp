#pragma once
// Helpers shared by the tamr subcommands: argument parsing into library types, and the error
// figures every command reports. Thin: no algorithm lives here.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tamr/tensor/tensor.hpp"

namespace tamr::cli {

/// "256,256,108" -> {256, 256, 108}; throws InvalidArgument naming `what` on anything else
/// (empty fields, zero, non-numbers).
std::vector<std::size_t> parse_size_list(const std::string& text, const std::string& what);

/// RMSE, PSNR over the original's range, relative error ||A - A~|| / ||A||.
struct ErrorFigures {
    double rmse = 0;
    double psnr_db = 0;
    double relative_error = 0;
    double value_min = 0;
    double value_max = 0;
};
ErrorFigures error_figures(TensorView<const float> original, TensorView<const float> approximation);

/// JSON for an error figure that may be infinite (a perfect reconstruction has PSNR +inf).
nlohmann::json json_number(double value);

}  // namespace tamr::cli
