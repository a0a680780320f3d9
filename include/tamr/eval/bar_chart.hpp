#pragma once
// A grouped bar chart as a standalone SVG file (no plotting dependency): the thesis's
// Fig. 5.3 style, one group per category, one bar per series.

#include <filesystem>
#include <string>
#include <vector>

namespace tamr {

struct BarChart {
    std::string title;
    std::string y_label;
    std::vector<std::string> categories;        ///< x axis groups (e.g. quantization schemes)
    std::vector<std::string> series;            ///< bars within a group (e.g. datasets)
    std::vector<std::vector<double>> values;    ///< values[series][category]; NaN = no bar
    std::vector<std::vector<double>> errors;    ///< optional whiskers (+- errors[series][category])
};

/// Writes `chart` as SVG (temporary name, then renamed). Throws IoError.
void write_svg(const BarChart& chart, const std::filesystem::path& path);

}  // namespace tamr
