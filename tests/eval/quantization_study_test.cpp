#include "tamr/eval/quantization_study.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "support/planted.hpp"
#include "support/temp_dir.hpp"
#include "tamr/eval/bar_chart.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

TEST(QuantizationStudy, FloatReferenceIsBestAndLogBeatsLinearAtEightBits) {
    const Tensor<float> v = blobs_volume(Shape{40, 36, 32}, 5);
    QuantizationStudyOptions o;
    o.brick = 16;
    o.brick_rank = 8;
    const auto rows = run_quantization_study(v.view(), o);
    ASSERT_EQ(rows.size(), 2 * thesis_quantization_schemes().size());
    std::map<std::pair<std::string, std::string>, QuantizationRow> by;
    for (const auto& r : rows) by[{r.scheme, r.layout}] = r;
    auto row = [&](const std::string& scheme, const std::string& layout) { return by.at({scheme, layout}); };
    for (const char* layout : {"whole", "bricked"}) {
        const double reference = row("U:32 B:32", layout).snr_db;
        for (const auto& r : rows)
            if (r.layout == layout) EXPECT_LE(r.snr_db, reference + 1e-6) << r.scheme << " " << layout;
        EXPECT_GT(row("U:16lin B:8log", layout).snr_db, row("U:16lin B:8lin", layout).snr_db) << layout;
        EXPECT_GE(row("U:16lin B:16lin", layout).snr_db, row("U:8lin B:16lin", layout).snr_db) << layout;
        // 8-bit cores take half the bytes of 16-bit ones, float four times.
        EXPECT_LT(row("U:16lin B:8log", layout).bytes_per_voxel, row("U:16lin B:16lin", layout).bytes_per_voxel);
        EXPECT_GT(row("U:32 B:32", layout).bytes_per_voxel, 1.8 * row("U:16lin B:16lin", layout).bytes_per_voxel);
    }
    // Whole volume: NNC = prod R + sum I R at float32 (plus the payload header).
    const double nnc = 20.0 * 18 * 16 + 40.0 * 20 + 36.0 * 18 + 32.0 * 16;
    EXPECT_NEAR(row("U:32 B:32", "whole").bytes_per_voxel * v.numel(), 4 * nnc, 200);
}

TEST(BarChart, WritesAnSvgWithEveryBarAndLabel) {
    test::TempDir dir;
    BarChart c;
    c.title = "t";
    c.y_label = "SNR [dB]";
    c.categories = {"U:32 B:32", "U:8lin B:8log+"};
    c.series = {"whole", "bricked"};
    c.values = {{20, 10}, {19, NAN}};
    write_svg(c, dir / "c.svg");
    const std::string svg = test::read_bytes(dir / "c.svg");
    EXPECT_EQ(svg.rfind("<svg", 0), 0u);
    std::size_t bars = 0;
    for (std::size_t at = svg.find("<rect x="); at != std::string::npos; at = svg.find("<rect x=", at + 1)) ++bars;
    EXPECT_EQ(bars, 3u + 2u);  // three bars (one NaN left out) and two legend boxes
    EXPECT_NE(svg.find("U:8lin B:8log+"), std::string::npos);
}

}  // namespace
}  // namespace tamr
