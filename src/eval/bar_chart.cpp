#include "tamr/eval/bar_chart.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "tamr/core/error.hpp"
#include "text_output.hpp"

namespace tamr {

namespace {

const char* kColors[] = {"#d9d9d9", "#4d4d4d", "#969696", "#6baed6", "#fd8d3c", "#74c476"};

}  // namespace

void write_svg(const BarChart& chart, const std::filesystem::path& path) {
    const double width = 80 + 60.0 * double(chart.categories.size()) * std::max<double>(1, double(chart.series.size()) / 3);
    const double height = 420, left = 70, right = 80, top = 40, bottom = 150;
    double lo = 0, hi = 0;
    const auto error_of = [&](std::size_t s, std::size_t c) {
        return s < chart.errors.size() && c < chart.errors[s].size() && std::isfinite(chart.errors[s][c]) ? chart.errors[s][c] : 0.0;
    };
    for (std::size_t s = 0; s < chart.values.size(); ++s)
        for (std::size_t c = 0; c < chart.values[s].size(); ++c) {
            const double v = chart.values[s][c];
            if (std::isfinite(v)) hi = std::max(hi, v + error_of(s, c)), lo = std::min(lo, v);
        }
    if (hi <= lo) hi = lo + 1;
    const double plot_w = width - left - right, plot_h = height - top - bottom;
    auto y_of = [&](double v) { return top + plot_h * (hi - v) / (hi - lo); };
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << width << "' height='" << height
        << "' font-family='sans-serif' font-size='11'>\n<rect width='100%' height='100%' fill='white'/>\n";
    svg << "<text x='" << width / 2 << "' y='20' text-anchor='middle' font-size='14'>" << detail::xml_escape(chart.title) << "</text>\n";
    // Grid lines and y labels at 5 steps.
    for (int i = 0; i <= 5; ++i) {
        const double v = lo + (hi - lo) * i / 5, y = y_of(v);
        char label[32];
        std::snprintf(label, sizeof label, "%.3g", v);
        svg << "<line x1='" << left << "' x2='" << width - right << "' y1='" << y << "' y2='" << y << "' stroke='#eee'/>\n";
        svg << "<text x='" << left - 6 << "' y='" << y + 4 << "' text-anchor='end'>" << label << "</text>\n";
    }
    svg << "<text transform='translate(16," << top + plot_h / 2 << ") rotate(-90)' text-anchor='middle'>" << detail::xml_escape(chart.y_label)
        << "</text>\n";
    const double group = plot_w / double(std::max<std::size_t>(1, chart.categories.size()));
    const double bar = group * 0.8 / double(std::max<std::size_t>(1, chart.series.size()));
    for (std::size_t c = 0; c < chart.categories.size(); ++c) {
        const double x0 = left + group * double(c) + group * 0.1;
        for (std::size_t s = 0; s < chart.series.size(); ++s) {
            const double v = s < chart.values.size() && c < chart.values[s].size() ? chart.values[s][c] : NAN;
            if (!std::isfinite(v)) continue;
            const double y = y_of(std::max(v, lo)), y0 = y_of(std::max(0.0, lo));
            svg << "<rect x='" << x0 + bar * double(s) << "' y='" << std::min(y, y0) << "' width='" << bar * 0.95
                << "' height='" << std::abs(y0 - y) << "' fill='" << kColors[s % 6] << "' stroke='#333' stroke-width='0.5'>"
                << "<title>" << detail::xml_escape(chart.series[s]) << " " << detail::xml_escape(chart.categories[c]) << ": " << v << "</title></rect>\n";
            if (const double e = error_of(s, c); e > 0) {
                const double cx = x0 + bar * (double(s) + 0.475);
                svg << "<line x1='" << cx << "' x2='" << cx << "' y1='" << y_of(v + e) << "' y2='" << y_of(std::max(lo, v - e))
                    << "' stroke='#000'/>\n";
            }
        }
        const double cx = x0 + group * 0.4;
        svg << "<text transform='translate(" << cx << "," << height - bottom + 12 << ") rotate(45)'>" << detail::xml_escape(chart.categories[c])
            << "</text>\n";
    }
    for (std::size_t s = 0; s < chart.series.size(); ++s) {
        const double x = left + 10 + 130.0 * double(s);
        svg << "<rect x='" << x << "' y='" << height - 22 << "' width='12' height='12' fill='" << kColors[s % 6]
            << "' stroke='#333' stroke-width='0.5'/><text x='" << x + 16 << "' y='" << height - 12 << "'>"
            << detail::xml_escape(chart.series[s]) << "</text>\n";
    }
    svg << "</svg>\n";
    detail::write_text_file(path, svg.str());
}

}  // namespace tamr
