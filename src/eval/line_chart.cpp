#include "tamr/eval/line_chart.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "tamr/core/error.hpp"
#include "tamr/image/image.hpp"
#include "text_output.hpp"

namespace tamr {

namespace {

const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f"};


}  // namespace

void write_svg(const LineChart& chart, const std::filesystem::path& path) {
    double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (const LineSeries& s : chart.series) {
        if (s.x.size() != s.y.size()) throw InvalidArgument("line chart: series " + s.name + " has x and y of different lengths");
        for (std::size_t i = 0; i < s.x.size(); ++i) {
            if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
            if ((chart.log_x && s.x[i] <= 0) || (chart.log_y && s.y[i] <= 0))
                throw InvalidArgument("line chart: a non-positive value on a logarithmic axis in " + s.name);
            x0 = std::min(x0, s.x[i]), x1 = std::max(x1, s.x[i]), y0 = std::min(y0, s.y[i]), y1 = std::max(y1, s.y[i]);
        }
    }
    if (!(x1 >= x0)) x0 = 0, x1 = 1;
    if (!(y1 >= y0)) y0 = 0, y1 = 1;
    const auto axis = [](double v, bool log) { return log ? std::log10(v) : v; };
    double ax0 = axis(x0, chart.log_x), ax1 = axis(x1, chart.log_x), ay0 = axis(y0, chart.log_y), ay1 = axis(y1, chart.log_y);
    if (ax1 - ax0 < 1e-12) ax0 -= 0.5, ax1 += 0.5;
    if (ay1 - ay0 < 1e-12) ay0 -= 0.5, ay1 += 0.5;
    const double pad_y = 0.05 * (ay1 - ay0);
    ay0 -= pad_y, ay1 += pad_y;
    const double width = 640, height = 420, left = 70, right = 170, top = 40, bottom = 50;
    const double pw = width - left - right, ph = height - top - bottom;
    const auto px = [&](double v) { return left + pw * (axis(v, chart.log_x) - ax0) / (ax1 - ax0); };
    const auto py = [&](double v) { return top + ph * (ay1 - axis(v, chart.log_y)) / (ay1 - ay0); };
    std::ostringstream svg;
    svg << "<svg xmlns='http://www.w3.org/2000/svg' width='" << width << "' height='" << height
        << "' font-family='sans-serif' font-size='11'>\n<rect width='100%' height='100%' fill='white'/>\n";
    svg << "<text x='" << (left + pw / 2) << "' y='20' text-anchor='middle' font-size='14'>" << detail::xml_escape(chart.title) << "</text>\n";
    svg << "<rect x='" << left << "' y='" << top << "' width='" << pw << "' height='" << ph << "' fill='none' stroke='#999'/>\n";
    for (int i = 0; i <= 5; ++i) {
        const double fx = ax0 + (ax1 - ax0) * i / 5, fy = ay0 + (ay1 - ay0) * i / 5;
        const double vx = chart.log_x ? std::pow(10.0, fx) : fx, vy = chart.log_y ? std::pow(10.0, fy) : fy;
        char lx[32], ly[32];
        std::snprintf(lx, sizeof lx, "%.3g", vx);
        std::snprintf(ly, sizeof ly, "%.3g", vy);
        const double gx = left + pw * i / 5, gy = top + ph * (5 - i) / 5;
        svg << "<line x1='" << gx << "' x2='" << gx << "' y1='" << top << "' y2='" << top + ph << "' stroke='#eee'/>\n";
        svg << "<line x1='" << left << "' x2='" << left + pw << "' y1='" << gy << "' y2='" << gy << "' stroke='#eee'/>\n";
        svg << "<text x='" << gx << "' y='" << top + ph + 14 << "' text-anchor='middle'>" << lx << "</text>\n";
        svg << "<text x='" << left - 6 << "' y='" << gy + 4 << "' text-anchor='end'>" << ly << "</text>\n";
    }
    svg << "<text x='" << left + pw / 2 << "' y='" << height - 12 << "' text-anchor='middle'>" << detail::xml_escape(chart.x_label) << "</text>\n";
    svg << "<text transform='translate(16," << top + ph / 2 << ") rotate(-90)' text-anchor='middle'>" << detail::xml_escape(chart.y_label)
        << "</text>\n";
    for (std::size_t k = 0; k < chart.series.size(); ++k) {
        const LineSeries& s = chart.series[k];
        const char* color = kColors[k % 8];
        std::ostringstream points;
        for (std::size_t i = 0; i < s.x.size(); ++i)
            if (std::isfinite(s.x[i]) && std::isfinite(s.y[i])) points << px(s.x[i]) << "," << py(s.y[i]) << " ";
        svg << "<polyline fill='none' stroke='" << color << "' stroke-width='1.5' points='" << points.str() << "'/>\n";
        for (std::size_t i = 0; i < s.x.size(); ++i)
            if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]))
                svg << "<circle cx='" << px(s.x[i]) << "' cy='" << py(s.y[i]) << "' r='2.5' fill='" << color << "'><title>"
                    << detail::xml_escape(s.name) << ": " << s.x[i] << ", " << s.y[i] << "</title></circle>\n";
        const double ly = top + 12 + 16.0 * double(k);
        svg << "<line x1='" << width - right + 10 << "' x2='" << width - right + 30 << "' y1='" << ly << "' y2='" << ly
            << "' stroke='" << color << "' stroke-width='2'/><text x='" << width - right + 36 << "' y='" << ly + 4 << "'>"
            << detail::xml_escape(s.name) << "</text>\n";
    }
    svg << "</svg>\n";
    detail::write_text_file(path, svg.str());
}

void write_png(const std::filesystem::path& path, TensorView<const float> image, float lo, float hi) {
    if (image.order() != 2) throw InvalidArgument("write_png: a 2-D image, got order " + std::to_string(image.order()));
    const std::size_t w = image.dim(0), h = image.dim(1);
    Image out{w, h, std::vector<std::uint8_t>(4 * w * h, 255)};
    const float scale = hi > lo ? 255.f / (hi - lo) : 0.f;
    // Image rows run downward; volume y grows upward in the viewer convention: flip.
    for (std::size_t y = 0; y < h; ++y)
        for (std::size_t x = 0; x < w; ++x) {
            const auto grey = static_cast<std::uint8_t>(std::clamp((image(x, y) - lo) * scale + 0.5f, 0.f, 255.f));
            std::uint8_t* px = out.rgba.data() + 4 * (x + w * (h - 1 - y));
            px[0] = px[1] = px[2] = grey;
        }
    write_png(path.string(), out);
}

Tensor<float> volume_slice(TensorView<const float> volume, std::size_t z) {
    if (volume.order() != 3 || z >= volume.dim(2)) throw InvalidArgument("volume_slice: slice outside the volume");
    Tensor<float> out(Shape{volume.dim(0), volume.dim(1)}, uninitialized);
    for (std::size_t y = 0; y < volume.dim(1); ++y)
        for (std::size_t x = 0; x < volume.dim(0); ++x) out(x, y) = volume(x, y, z);
    return out;
}

Tensor<float> max_projection(TensorView<const float> volume) {
    if (volume.order() != 3) throw InvalidArgument("max_projection: an order-3 volume");
    Tensor<float> out(Shape{volume.dim(0), volume.dim(1)}, uninitialized);
    for (std::size_t y = 0; y < volume.dim(1); ++y)
        for (std::size_t x = 0; x < volume.dim(0); ++x) {
            float m = -INFINITY;
            for (std::size_t z = 0; z < volume.dim(2); ++z) m = std::max(m, volume(x, y, z));
            out(x, y) = m;
        }
    return out;
}

}  // namespace tamr
