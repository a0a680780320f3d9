// The evaluation studies end to end on small volumes: rd.csv well formed and every method's
// PSNR rising with its rate; feature panels and truncation tables; the chart and PNG writers.
#include "tamr/eval/studies.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

#include "tamr/config.hpp"
#include "support/raw_source.hpp"
#include "tamr/core/error.hpp"
#include "tamr/eval/line_chart.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

std::string read_text(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& p, std::string& header) {
    std::istringstream lines(read_text(p));
    std::getline(lines, header);
    std::vector<std::vector<std::string>> rows;
    for (std::string line; std::getline(lines, line);) {
        std::vector<std::string> cells;
        std::stringstream cell(line);
        for (std::string c; std::getline(cell, c, ',');) cells.push_back(c);
        rows.push_back(cells);
    }
    return rows;
}

TEST(RdStudy, CsvIsWellFormedAndPsnrRisesWithTheRateForEveryMethod) {
    test::TempDir dir;
    auto source = test::raw_source(dir, blobs_volume(Shape{40, 36, 34}, 9));
    RdOptions r;
    r.ta_ranks = {4, 8, 16};
    r.bricked_ranks = {4, 10};
    r.global_ranks = {8, 16};
    r.zfp_rates = {1, 2, 4, 8};
    r.coded_steps = {0.003, 0.03};
    r.global_coded_steps = {0.003, 0.03};
    r.zfp_tolerances = {1e-3, 1e-2};
    r.bounded_errors = {0, 0.002, 0.02};  // f32: 0 is skipped
    r.scratch = dir / "scratch";
    const auto points = rd_study(*source, r);
    write_rd(points, dir / "out", "blobs");
    std::string header;
    const auto rows = read_csv(dir / "out" / "rd.csv", header);
    EXPECT_EQ(header, "method,param,bits_per_voxel,nnc,rmse,psnr_db,max_error");
    // Without ZFP its two series are left out (the study says so).
    ASSERT_EQ(rows.size(), 3u + 2 + 2 + 2 + 2 + 2 * 2 + 3 * 3 + (TAMR_WITH_ZFP ? 4 + 2 : 0));
    std::map<std::string, std::vector<std::pair<double, double>>> by_method;  // bits -> psnr
    std::map<std::string, std::vector<std::uint64_t>> nncs;
    for (const auto& row : rows) {
        ASSERT_EQ(row.size(), 7u);
        for (std::size_t c = 2; c < 7; ++c) EXPECT_NO_THROW((void)std::stod(row[c])) << row[c];
        by_method[row[0]].push_back({std::stod(row[2]), std::stod(row[5])});
        nncs[row[0]].push_back(std::stoull(row[3]));
        // The error-bounded series keep their bound (param) as the largest error.
        if (row[0].find("-bounded") != std::string::npos) EXPECT_LE(std::stod(row[6]), std::stod(row[1])) << row[0];
    }
    EXPECT_EQ(by_method.size(), TAMR_WITH_ZFP ? 12u : 10u);
    EXPECT_EQ(by_method["tamr-global-bounded"].size(), 2u);
    for (auto& [method, pts] : by_method) {
        std::sort(pts.begin(), pts.end());
        for (std::size_t i = 1; i < pts.size(); ++i) EXPECT_GT(pts[i].second, pts[i - 1].second) << method;
    }
    // The wavelets keep exactly the NNC of each TA point.
    EXPECT_EQ(nncs["haar"], nncs["ta"]);
    EXPECT_EQ(nncs["cdf97"], nncs["ta"]);
    EXPECT_EQ(nncs["ta"][0], 4u * 4 * 4 + 4 * (40 + 36 + 34));
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / "rd_rmse_nnc.svg"));
    EXPECT_TRUE(std::filesystem::exists(dir / "out" / "rd_psnr_bpv.svg"));
    EXPECT_FALSE(std::filesystem::exists(dir / "scratch" / "bricked_4.tamr"));  // containers cleaned up
    r.ta_ranks = {35};
    EXPECT_THROW(rd_study(*source, r), InvalidArgument);
}

// The studies of images need PNG (components_test.cpp checks the message without it).
#if TAMR_WITH_PNG
TEST(FeatureStudy, PanelsForEveryMethodAndRankWithFeatureErrors) {
    test::TempDir dir;
    const Tensor<float> v = make_dental_source({40, 40, 40})->read_all();
    FeatureOptions f;
    f.ranks = {8, 16};
    const auto panels = feature_study(v.view(), f, dir / "f");
    ASSERT_EQ(panels.size(), 1u + 2 + 3 * 2);
    EXPECT_EQ(panels[0].method, "original");
    EXPECT_EQ(panels[0].rmse, 0.0);
    EXPECT_EQ(panels[0].feature_rmse, 0.0);  // the original against itself
    // TA panels come largest rank first; more rank, less error.
    EXPECT_EQ(panels[1].rank, 16u);
    EXPECT_LT(panels[1].rmse, panels[2].rmse);
    for (const auto& p : panels) {
        EXPECT_TRUE(std::filesystem::exists(dir / "f" / p.slice_png)) << p.slice_png;
        EXPECT_TRUE(std::filesystem::exists(dir / "f" / p.mip_png)) << p.mip_png;
    }
    // Equal NNC across methods at each rank.
    for (const auto& p : panels)
        if (p.method != "original" && p.method != "ta")
            EXPECT_EQ(p.nnc, (p.rank == 16 ? panels[1] : panels[2]).nnc) << p.method;
    EXPECT_NE(read_text(dir / "f" / "features.md").find("| cdf97 | 8"), std::string::npos);
    f.slice = 40;
    EXPECT_THROW(feature_study(v.view(), f, dir / "g"), InvalidArgument);
}

TEST(TruncationStudy, TruncationStaysCloseToDirectDecompositions) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{32, 32, 32}, 2);
    const auto rows = truncation_study(v.view(), {}, dir / "t");
    ASSERT_EQ(rows.size(), 2u);  // base 16: ranks 8, 4
    EXPECT_EQ(rows[0].rank, 8u);
    for (const auto& r : rows) {
        EXPECT_GT(r.rmse_truncated, 0);
        // A direct HOOI at rank R fits at least about as well as a truncated larger one.
        EXPECT_LE(r.rmse_direct, r.rmse_truncated * 1.01);
    }
    EXPECT_LT(rows[0].rmse_truncated, rows[1].rmse_truncated);
    EXPECT_TRUE(std::filesystem::exists(dir / "t" / "truncated_4_slice.png"));
    EXPECT_THROW(truncation_study(v.view(), {17}, dir / "t"), InvalidArgument);
}

#endif

TEST(Charts, LineChartsAndPngsAreWrittenAndBadInputRefused) {
    test::TempDir dir;
    LineChart c{"t", "x", "y", true, false, {{"a", {1, 10, 100}, {3, 2, 1}}, {"b", {2, 20}, {1, 0.5}}}};
    write_svg(c, dir / "c.svg");
    const std::string svg = read_text(dir / "c.svg");
    std::size_t polylines = 0;
    for (std::size_t at = svg.find("<polyline"); at != std::string::npos; at = svg.find("<polyline", at + 1)) ++polylines;
    EXPECT_EQ(polylines, 2u);
    c.series[0].x[0] = 0;  // zero on a log axis
    EXPECT_THROW(write_svg(c, dir / "bad.svg"), InvalidArgument);
    c.series[0].x.pop_back();
    EXPECT_THROW(write_svg(c, dir / "bad.svg"), InvalidArgument);
    Tensor<float> image(Shape{7, 5});
    for (std::size_t i = 0; i < image.numel(); ++i) image.data()[i] = float(i);
    if (TAMR_WITH_PNG) {
        write_png(dir / "i.png", image.view(), 0, 34);
        const std::string png = read_text(dir / "i.png");
        ASSERT_GT(png.size(), 24u);
        EXPECT_EQ(png.substr(1, 3), "PNG");
        EXPECT_EQ(static_cast<unsigned char>(png[19]), 7u);  // IHDR width (big endian, low byte)
        EXPECT_EQ(static_cast<unsigned char>(png[23]), 5u);  // IHDR height
    }
    const Tensor<float> vol = blobs_volume(Shape{6, 5, 4}, 1);
    const Tensor<float> mip = max_projection(vol.view());
    for (std::size_t z = 0; z < 4; ++z) EXPECT_GE(mip(2, 3), vol(2, 3, z));
    EXPECT_EQ(volume_slice(vol.view(), 3)(4, 1), vol(4, 1, 3));
}

}  // namespace
}  // namespace tamr
