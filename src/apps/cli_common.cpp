#include "cli_common.hpp"

#include <charconv>
#include <cmath>
#include <limits>

#include "tamr/core/error.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr::cli {

std::vector<std::size_t> parse_size_list(const std::string& text, const std::string& what) {
    std::vector<std::size_t> values;
    std::size_t start = 0;
    while (start <= text.size()) {
        const std::size_t end = std::min(text.find(',', start), text.size());
        const std::string field = text.substr(start, end - start);
        std::size_t value = 0;
        const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), value);
        if (field.empty() || ec != std::errc() || ptr != field.data() + field.size())
            throw InvalidArgument(what + " '" + text + "': '" + field + "' is not a positive integer");
        if (value == 0) throw InvalidArgument(what + " '" + text + "': zero is not allowed");
        values.push_back(value);
        start = end + 1;
    }
    return values;
}

ErrorFigures error_figures(TensorView<const float> original, TensorView<const float> approximation) {
    ErrorFigures f;
    const ValueRange range = value_range(original);
    f.value_min = range.min;
    f.value_max = range.max;
    const double error = distance(original, approximation);
    const double norm = frobenius_norm(original);
    f.rmse = error / std::sqrt(static_cast<double>(std::max<std::size_t>(1, original.numel())));
    f.relative_error = norm > 0 ? error / norm : 0.0;
    const double span = range.max - range.min;
    f.psnr_db = f.rmse > 0 ? 20.0 * std::log10(span / f.rmse) : std::numeric_limits<double>::infinity();
    return f;
}

nlohmann::json json_number(double value) {
    if (std::isfinite(value)) return value;
    return value > 0 ? "inf" : (value < 0 ? "-inf" : "nan");
}

}  // namespace tamr::cli
