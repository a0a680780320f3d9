// End-to-end tests of the tamr executable: bad input gives one clear line on stderr and an
// exit status in [1, 128); a decomposition's JSON and model file are checked by value.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/cli_runner.hpp"
#include "support/planted.hpp"
#include "support/temp_dir.hpp"
#include "tamr/config.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

// TAMR_REQUIRE_GL=1 (make test, .ci/run): the GL paths must run, an EGL error is a failure.
bool gl_required() {
    const char* v = std::getenv("TAMR_REQUIRE_GL");
    return v && std::string(v) == "1";
}

struct Result {
    int status = -1;
    std::string out;
    std::string err;
};

class CliTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = std::filesystem::temp_directory_path() /
               ("tamr_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
        std::filesystem::create_directories(dir_);
        // A 12x10x8 float volume of multilinear rank (3,3,3).
        Tensor<double> planted = test::planted_tensor<double>(Shape{12, 10, 8}, {3, 3, 3}, 4);
        Tensor<float> v(planted.shape());
        for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = static_cast<float>(40 * planted.data()[i]);
        write_raw(dir_ / "vol.raw", v.view(), DType::f32);
        volume_ = v;
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }

    Result tamr(const std::string& args) {
        const auto out = dir_ / "stdout", err = dir_ / "stderr";
        const std::string command = std::string(TAMR_EXECUTABLE) + " " + args + " >" + out.string() + " 2>" + err.string();
        Result r;
        const int raw = std::system(command.c_str());
        r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 1000;
        r.out = slurp(out);
        r.err = slurp(err);
        return r;
    }
    static std::string slurp(const std::filesystem::path& p) {
        std::ifstream in(p);
        std::stringstream s;
        s << in.rdbuf();
        return s.str();
    }
    // One line on stderr that contains `fragment`, and a failure status below 128.
    void expect_clear_error(const std::string& args, const std::string& fragment) {
        const Result r = tamr(args);
        EXPECT_GT(r.status, 0) << args;
        EXPECT_LT(r.status, 128) << args;
        EXPECT_NE(r.err.find(fragment), std::string::npos) << "args: " << args << "\nstderr: " << r.err;
        EXPECT_LE(std::count(r.err.begin(), r.err.end(), '\n'), 2) << r.err;
    }
    std::string vol() const { return (dir_ / "vol.raw").string(); }
    // The full-resolution extraction of `container` by value: voxel for voxel what the library
    // decodes (order, type, region), and near its `original` (RMSE a small share of the range).
    void expect_extraction_matches(const std::filesystem::path& container, const std::filesystem::path& original) {
        const auto full = dir_ / "full.raw";
        const Result e = tamr("-q extract " + container.string() + " -o " + full.string());
        ASSERT_EQ(e.status, 0) << e.err;
        const Tensor<float> a = open_volume(original.string())->read_all();
        const Tensor<float> b = read_raw(full, a.shape(), DType::f32);
        double mean = 0, lo = a.data()[0], hi = lo;
        for (std::size_t i = 0; i < a.numel(); ++i) mean += a.data()[i], lo = std::min<double>(lo, a.data()[i]), hi = std::max<double>(hi, a.data()[i]);
        mean /= double(a.numel());
        double spread = 0, error = 0;
        for (std::size_t i = 0; i < a.numel(); ++i) {
            spread += (a.data()[i] - mean) * (a.data()[i] - mean);
            error += (double(a.data()[i]) - b.data()[i]) * (double(a.data()[i]) - b.data()[i]);
        }
        const double rmse = std::sqrt(error / double(a.numel())), sigma = std::sqrt(spread / double(a.numel()));
        EXPECT_LT(rmse, 0.15 * (hi - lo)) << container << " (spread " << sigma << ")";
        const Tensor<float> decoded = extract_region(*ContainerReader::open(container), ExtractRequest{});
        ASSERT_EQ(decoded.shape(), a.shape());
        EXPECT_EQ(test::max_abs_difference<float>(decoded.view(), b.view()), 0.0) << container;
    }
    std::filesystem::path dir_;
    Tensor<float> volume_;
};

TEST_F(CliTest, VersionAndHelp) {
    const Result v = tamr("--version");
    EXPECT_EQ(v.status, 0);
    EXPECT_NE(v.out.find("tamr 0."), std::string::npos);
    // --quiet after the subcommand silences it too.
    const Result q = tamr("info " + vol() + " --dims 12,10,8 --type f32 --quiet");
    EXPECT_EQ(q.status, 0) << q.err;
    EXPECT_TRUE(q.err.empty()) << q.err;
    const Result h = tamr("decompose --help");
    EXPECT_EQ(h.status, 0);
    for (const char* option : {"--dims", "--type", "--rank", "--error", "--method", "--iterations", "--init"})
        EXPECT_NE(h.out.find(option), std::string::npos) << option;
}

TEST_F(CliTest, RankLargerThanADimIsAnError) {
    expect_clear_error("decompose " + vol() + " --dims 12,10,8 --type f32 --rank 9", "rank 9 of mode 3");
}

TEST_F(CliTest, ZeroOrMissingDimsAreErrors) {
    expect_clear_error("decompose " + vol() + " --dims 12,0,8 --type f32 --rank 2", "zero");
    expect_clear_error("decompose " + vol() + " --type f32 --rank 2", "--dims");
    expect_clear_error("decompose " + vol() + " --dims 12,,8 --type f32 --rank 2", "not a positive integer");
}

TEST_F(CliTest, FileSizeThatDoesNotMatchDimsTimesTypeIsAnError) {
    expect_clear_error("decompose " + vol() + " --dims 12,10,8 --type u16 --rank 2", "need 1920");
}

TEST_F(CliTest, UnknownMethodTypeOrMissingFileAreErrors) {
    expect_clear_error("decompose " + vol() + " --dims 12,10,8 --type f32 --rank 2 --method magic", "magic");
    expect_clear_error("decompose " + vol() + " --dims 12,10,8 --type f17 --rank 2", "f17");
    expect_clear_error("decompose " + (dir_ / "nope.raw").string() + " --dims 12,10,8 --type f32 --rank 2", "nope.raw");
    expect_clear_error("decompose " + vol() + " --dims 12,10,8 --type f32", "exactly one of --rank and --error");
    expect_clear_error("reconstruct " + vol() + " -o " + (dir_ / "x.raw").string(), "bad magic");
}

TEST_F(CliTest, DecomposeReportsTheFiguresAndReconstructInvertsIt) {
    const auto model = dir_ / "m.tamrmodel";
    const Result r = tamr("decompose " + vol() + " --dims 12,10,8 --type f32 --rank 3 --method hooi -o " + model.string());
    ASSERT_EQ(r.status, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["dims"], (std::vector<int>{12, 10, 8}));
    EXPECT_EQ(j["ranks"], (std::vector<int>{3, 3, 3}));
    EXPECT_EQ(j["nnc"].get<int>(), 27 + 3 * (12 + 10 + 8));
    EXPECT_GT(j["fit"].get<double>(), 0.9999);
    EXPECT_LT(j["relative_error"].get<double>(), 1e-4);
    EXPECT_GT(j["psnr_db"].get<double>(), 80.0);
    for (const char* phase : {"total", "gram", "eig", "ttm", "core"}) EXPECT_TRUE(j["seconds"].contains(phase)) << phase;
    EXPECT_NE(r.err.find("iteration 1"), std::string::npos);

    const auto out = dir_ / "back.raw";
    const Result back = tamr("reconstruct " + model.string() + " -o " + out.string());
    ASSERT_EQ(back.status, 0) << back.err;
    const Tensor<float> v = read_raw(out, Shape{12, 10, 8}, DType::f32);
    EXPECT_LT(test::max_abs_difference<float>(v.view(), volume_.view()), 0.01);
    // A truncated reconstruction is worse but still the right size.
    const Result low = tamr("reconstruct " + model.string() + " --rank 1 --type u8 -o " + out.string());
    ASSERT_EQ(low.status, 0) << low.err;
    EXPECT_EQ(std::filesystem::file_size(out), 960u);
    expect_clear_error("reconstruct " + model.string() + " --rank 4 -o " + out.string(), "exceeds the stored rank 3");
}

TEST_F(CliTest, EveryMethodAndTheErrorTargetRun) {
    for (const char* method : {"hosvd", "hoeigs", "sthosvd", "hooi", "cp"}) {
        const Result r = tamr(std::string("-q decompose ") + vol() + " --dims 12,10,8 --type f32 --rank 3 --method " + method);
        ASSERT_EQ(r.status, 0) << method << ": " << r.err;
        const nlohmann::json j = nlohmann::json::parse(r.out);
        EXPECT_EQ(j["method"], method);
        EXPECT_GT(j["fit"].get<double>(), 0.8) << method;
        EXPECT_TRUE(r.err.empty()) << r.err;
    }
    const Result e = tamr("-q decompose " + vol() + " --dims 12,10,8 --type f32 --error 0.001 --method hooi");
    ASSERT_EQ(e.status, 0) << e.err;
    const nlohmann::json j = nlohmann::json::parse(e.out);
    EXPECT_LE(j["relative_error"].get<double>(), 0.001);
    EXPECT_EQ(j["ranks"], (std::vector<int>{3, 3, 3}));
}

TEST_F(CliTest, InfoReportsDimsTypeSpacingAndRangeAsJson) {
    const Result r = tamr("info " + vol() + " --dims 12,10,8 --type f32 --json");
    ASSERT_EQ(r.status, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["dims"], (std::vector<int>{12, 10, 8}));
    EXPECT_EQ(j["dtype"], "f32");
    EXPECT_EQ(j["spacing"], (std::vector<double>{1, 1, 1}));
    const ValueRange range = value_range<float>(volume_.view());
    EXPECT_EQ(j["min"].get<double>(), range.min);
    EXPECT_EQ(j["max"].get<double>(), range.max);
    EXPECT_EQ(j["bytes"].get<int>(), 12 * 10 * 8 * 4);
    const Result text = tamr("info " + vol() + " --dims 12,10,8 --type f32");
    EXPECT_NE(text.out.find("12 x 10 x 8"), std::string::npos) << text.out;
}

TEST_F(CliTest, ConvertCropsDownsamplesAndRetypesAndKeepsTheTypeByDefault) {
    const auto nrrd = dir_ / "v.nrrd";
    const Result a = tamr("-q convert " + vol() + " " + nrrd.string() + " --dims 12,10,8 --type f32");
    ASSERT_EQ(a.status, 0) << a.err;
    const Result j = tamr("info " + nrrd.string() + " --json");
    ASSERT_EQ(j.status, 0) << j.err;
    EXPECT_EQ(nlohmann::json::parse(j.out)["dtype"], "f32");
    // Crop and halve: output voxel (1,0,1) is the mean of the 2^3 block at box (2..3, 0..1, 2..3).
    const auto small = dir_ / "small.raw";
    const Result b = tamr("-q convert " + nrrd.string() + " " + small.string() + " --box 2,2,2,10,8,8 --downsample 2");
    ASSERT_EQ(b.status, 0) << b.err;
    const Tensor<float> s = read_raw(small, Shape{4, 3, 3}, DType::f32);
    double mean = 0;
    for (int z = 0; z < 2; ++z)
        for (int y = 0; y < 2; ++y)
            for (int x = 0; x < 2; ++x) mean += volume_(2 + 2 + x, 2 + y, 2 + 2 + z) / 8.0;
    EXPECT_NEAR(s(1, 0, 1), mean, 1e-4);
    const auto u8 = dir_ / (TAMR_WITH_TIFF ? "v8.tif" : "v8.nrrd");
    const Result c = tamr("-q convert " + nrrd.string() + " " + u8.string() + " --type u8");
    ASSERT_EQ(c.status, 0) << c.err;
    EXPECT_EQ(nlohmann::json::parse(tamr("info " + u8.string() + " --json").out)["dtype"], "u8");
}

TEST_F(CliTest, BadVolumesGiveOneLineExitTwoAndNoOutputFile) {
    const auto nan = dir_ / "nan.raw";
    Tensor<float> v(Shape{4, 4, 4});
    v(1, 2, 3) = std::numeric_limits<float>::quiet_NaN();
    write_raw(nan, v.view(), DType::f32);
    const Result r = tamr("convert " + nan.string() + " " + (dir_ / "out.nrrd").string() + " --dims 4,4,4 --type f32");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("NaN at voxel (1, 2, 3)"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir_ / "out.nrrd"));
    for (const auto& e : std::filesystem::directory_iterator(dir_))
        EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
    const Result ok = tamr("-q convert " + nan.string() + " " + (dir_ / "out.nrrd").string() +
                           " --dims 4,4,4 --type f32 --nonfinite=zero");
    EXPECT_EQ(ok.status, 0) << ok.err;
    test::write_bytes(dir_ / "bad.nrrd", "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\nshort");
    expect_clear_error("info " + (dir_ / "bad.nrrd").string(), "bad.nrrd");
    EXPECT_EQ(tamr("info " + (dir_ / "bad.nrrd").string()).status, 2);
    expect_clear_error("convert " + vol() + " " + (dir_ / "x.jpg").string() + " --dims 12,10,8 --type f32", "cannot write '.jpg'");
}

TEST_F(CliTest, CompressInfoAndExtractAContainer) {
    const auto nrrd = dir_ / "b.nrrd";
    ASSERT_EQ(tamr("-q synth procedural --size 40,33,29 -o " + nrrd.string()).status, 0);
    const auto out = dir_ / "b.tamr";
    const Result c = tamr("-q compress " + nrrd.string() + " -o " + out.string() + " --rank 8 --quant \"U:16lin B:8log+\"");
    ASSERT_EQ(c.status, 0) << c.err;
    EXPECT_NE(c.out.find("bytes per voxel"), std::string::npos) << c.out;
    const nlohmann::json j = nlohmann::json::parse(tamr("info " + out.string() + " --json").out);
    EXPECT_EQ(j["format"], "tamr");
    EXPECT_EQ(j["dims"], (std::vector<int>{40, 33, 29}));
    EXPECT_EQ(j["rank"], 8);
    EXPECT_EQ(j["quantization"], "U:16lin B:8log+");
    ASSERT_EQ(j["levels"].size(), 2u);
    EXPECT_EQ(j["levels"][1]["dims"], (std::vector<int>{20, 17, 15}));
    const auto level1 = dir_ / "l1.raw";
    const Result e = tamr("-q extract " + out.string() + " --level 1 --rank 4 -o " + level1.string());
    ASSERT_EQ(e.status, 0) << e.err;
    EXPECT_EQ(std::filesystem::file_size(level1), 20u * 17 * 15 * 4);
    expect_extraction_matches(out, nrrd);
    expect_clear_error("extract " + out.string() + " --level 2 -o " + level1.string(), "--level 2 outside [0, 1]");
    expect_clear_error("extract " + out.string() + " --rank 9 -o " + level1.string(), "exceeds the stored rank 8");
    test::write_bytes(dir_ / "cut.tamr", test::read_bytes(out).substr(0, 700));
    expect_clear_error("info " + (dir_ / "cut.tamr").string(), "cut.tamr");
    expect_clear_error("compress " + nrrd.string() + " -o " + out.string() + " --model voxels", "--model voxels");
    expect_clear_error("compress " + nrrd.string() + " -o " + out.string() + " --lod-ranks 2,4", "--lod-ranks is for --model global");
}

// The error-bounded mode from the command line: a 16-bit volume compressed losslessly comes back
// byte for byte from `tamr extract`; info --bytes says what the residuals take; conflicting or
// unholdable bounds are one-line errors.
TEST_F(CliTest, MaxErrorZeroIsLosslessAndBadBoundsAreClearErrors) {
    const auto raw = dir_ / "s.raw", out = dir_ / "s.tamr", back = dir_ / "back.raw";
    Tensor<float> samples = blobs_volume(Shape{60, 33, 29}, 3);
    for (float& v : samples.values()) v = std::round(3000 * v);
    write_raw(raw, samples.view(), DType::u16);
    const std::string input = raw.string() + " --dims 60,33,29 --type u16";
    // 32^3 bricks: two levels (the brick probe's 64^3 would hold this volume in one brick).
    const Result c = tamr("compress " + input + " -o " + out.string() + " --max-error 0 --brick 32");
    ASSERT_EQ(c.status, 0) << c.err;
    EXPECT_NE(c.err.find("kept trial"), std::string::npos) << c.err;
    EXPECT_EQ(c.err.find("brick probe"), std::string::npos) << c.err;  // an edge given: no probe
    EXPECT_NE(c.out.find("PSNR inf dB, rmse 0"), std::string::npos) << c.out;
    ASSERT_EQ(tamr("-q extract " + out.string() + " -o " + back.string()).status, 0);
    EXPECT_EQ(test::read_bytes(back), test::read_bytes(raw));
    const nlohmann::json bytes = nlohmann::json::parse(tamr("info " + out.string() + " --bytes --json").out);
    EXPECT_GT(bytes["levels"][0]["residuals"].get<double>(), 0.0);
    EXPECT_EQ(bytes["levels"][1]["residuals"].get<double>(), 0.0);  // level 0 only
    expect_clear_error("compress " + input + " -o " + out.string() + " --max-error 1 --bpv 1", "--max-error bounds the error");
    expect_clear_error("compress " + vol() + " --dims 12,10,8 --type f32 -o " + out.string() + " --max-error 0", "lossless");
    expect_clear_error("compress " + input + " -o " + out.string() + " --max-error -1", "max error");
}

TEST_F(CliTest, CompressesModelTwoWithLodErrors) {
    const auto nrrd = dir_ / "g.nrrd";
    ASSERT_EQ(tamr("-q synth procedural --size 40,33,29 -o " + nrrd.string()).status, 0);
    const auto out = dir_ / "g.tamr";
    const Result c = tamr("-q compress " + nrrd.string() + " -o " + out.string() +
                          " --model global --brick 16 --border 3 --rank 6 --lod-ranks 2,4,6");
    ASSERT_EQ(c.status, 0) << c.err;
    EXPECT_NE(c.out.find("global HOOI fit"), std::string::npos) << c.out;
    const nlohmann::json j = nlohmann::json::parse(tamr("info " + out.string() + " --json --bricks").out);
    EXPECT_EQ(j["model"], "global");
    EXPECT_GT(j["bases_bytes"].get<std::size_t>(), 0u);
    EXPECT_LT(j["bases_bytes"].get<std::size_t>(), j["bytes"].get<std::size_t>());
    EXPECT_EQ(j["lod_ranks"], (std::vector<int>{2, 4, 6}));
    ASSERT_EQ(j["levels"].size(), 3u);
    const auto& errors = j["levels"][0]["lod_errors"];
    ASSERT_EQ(errors.size(), 3u);
    EXPECT_GT(errors[0]["mean"].get<double>(), errors[2]["mean"].get<double>());
    ASSERT_EQ(j["bricks"].size(), 3u * 3 * 2 + 2 * 2 + 1);
    EXPECT_EQ(j["bricks"][0]["lod_errors"].size(), 3u);
    EXPECT_NE(tamr("info " + out.string()).out.find("LOD errors"), std::string::npos);
    const auto level1 = dir_ / "g1.raw";
    const Result e = tamr("-q extract " + out.string() + " --level 1 --rank 4 -o " + level1.string());
    ASSERT_EQ(e.status, 0) << e.err;
    EXPECT_EQ(std::filesystem::file_size(level1), 20u * 17 * 15 * 4);
    expect_extraction_matches(out, nrrd);
    expect_clear_error("compress " + nrrd.string() + " -o " + out.string() + " --model global --lod-ranks 4,2", "ascend");
    expect_clear_error("compress " + nrrd.string() + " -o " + out.string() + " --model global --rank 6 --lod-ranks 8",
                       "LOD rank 8");
    expect_clear_error("compress " + nrrd.string() + " -o " + out.string() + " --model global --block-order random",
                       "--block-order random");
    // Fig. 6.9's statistics: one row per level and rank, and a chart.
    const auto lod = dir_ / "lod";
    ASSERT_EQ(tamr("-q eval lod " + out.string() + " -o " + lod.string()).status, 0);
    const std::string csv = test::read_bytes(lod / "lod.csv");
    EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 3 * 3) << csv;
    EXPECT_TRUE(std::filesystem::exists(lod / "lod_g.svg"));
    const auto m1 = dir_ / "m1.tamr";
    ASSERT_EQ(tamr("-q compress " + nrrd.string() + " -o " + m1.string() + " --rank 4").status, 0);
    expect_clear_error("eval lod " + m1.string() + " -o " + lod.string(), "records no LOD errors");
}

TEST_F(CliTest, EvalMipmapComparesMipmappedFactorsWithADirectDecomposition) {
    const auto nrrd = dir_ / "m.nrrd";
    ASSERT_EQ(tamr("-q synth marschner-lobb --size 24,20,16 -o " + nrrd.string()).status, 0);
    const auto csv = dir_ / "mip.csv";
    const Result r = tamr("-q eval mipmap " + nrrd.string() + " --rank 6 --levels 3 --csv " + csv.string());
    ASSERT_EQ(r.status, 0) << r.err;
    std::istringstream lines(test::read_bytes(csv));
    std::string line;
    std::getline(lines, line);
    EXPECT_EQ(line, "level,dims,rank,rmse_mipmapped,rmse_direct,psnr_mipmapped_db,psnr_direct_db");
    std::vector<std::vector<std::string>> rows;
    while (std::getline(lines, line)) {
        std::vector<std::string> cells;
        std::stringstream cell(line);
        for (std::string c; std::getline(cell, c, ',');) cells.push_back(c);
        rows.push_back(cells);
    }
    ASSERT_EQ(rows.size(), 3u);
    EXPECT_EQ(rows[0][3], rows[0][4]);  // level 0: the same model both ways
    EXPECT_EQ(rows[1][1], "12x10x8");
    // The direct decomposition of each level is HOOI-optimal at its rank; mipmapping is close.
    for (std::size_t l = 1; l < 3; ++l) EXPECT_GE(std::stod(rows[l][3]) * 1.0001, std::stod(rows[l][4]));
}

#if TAMR_WITH_ZFP
TEST_F(CliTest, BenchDecodeReportsRatesAgainstTheGemmBound) {
    const Result r = tamr("-q bench decode --brick 16 --rank 8 --k 4 --threads 1 --seconds 0.2 --json");
    ASSERT_EQ(r.status, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_GT(j["voxels_per_second"].get<double>(), 0);
    // FLOPs of the three products per voxel: 2 (K^3 S + K^2 S^2 + K S^3) / S^3.
    EXPECT_DOUBLE_EQ(j["flops_per_voxel"].get<double>(), 2.0 * (64 * 16 + 16 * 256 + 4 * 4096) / 4096.0);
    EXPECT_GT(j["gemm_flops_per_second"].get<double>(), 0);
    EXPECT_GT(j["efficiency"].get<double>(), 0);
    // ZFP at the rate of the container, on the same volume.
    EXPECT_NEAR(j["zfp_bits_per_voxel"].get<double>(), j["bits_per_voxel"].get<double>(), 0.05 * j["bits_per_voxel"].get<double>());
    EXPECT_GT(j["zfp_voxels_per_second"].get<double>(), 0);
    EXPECT_GT(j["psnr_db"].get<double>(), 10);
    // The whole-level figure: the same extraction (its PSNR is the volume's above), and ZFP's
    // accuracy mode at no lower PSNR.
    const auto& level = j["level"];
    EXPECT_GT(level["tamr"]["voxels_per_second"].get<double>(), 0);
    EXPECT_NEAR(level["tamr"]["psnr_db"].get<double>(), j["psnr_db"].get<double>(), 1e-9);
    EXPECT_GE(level["zfp_accuracy"]["psnr_db"].get<double>(), level["tamr"]["psnr_db"].get<double>() - 1e-9);
    EXPECT_GT(level["zfp_accuracy"]["voxels_per_second"].get<double>(), 0);
    expect_clear_error("bench decode --k 9 --rank 8 --brick 16", "--k");
    expect_clear_error("bench decode --backend cuda", "cuda");
    expect_clear_error("bench decode --model octree", "--model octree");
    expect_clear_error("bench decode --output u8", "--output u8");
}

#endif

TEST_F(CliTest, BenchDecodeRunsModelTwoWithSixteenBitOutput) {
    const Result r = tamr("-q bench decode --model global --output u16 --brick 28 --rank 8 --k 8 --threads 1 --seconds 0.2 --no-zfp --json");
    ASSERT_EQ(r.status, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["model"], "global");
    EXPECT_EQ(j["output"], "u16");
    EXPECT_GT(j["voxels_per_second"].get<double>(), 0);
    EXPECT_GT(j["level"]["tamr"]["voxels_per_second"].get<double>(), 0);
    EXPECT_FALSE(j.contains("zfp_voxels_per_second"));
    EXPECT_FALSE(j["level"].contains("zfp_accuracy"));
}

}  // namespace
#if TAMR_WITH_GL
TEST_F(CliTest, RenderAndSliceWritePngsOfAContainer) {
    const auto nrrd = dir_ / "r.nrrd";
    ASSERT_EQ(tamr("-q synth procedural --size 40,33,29 -o " + nrrd.string()).status, 0);
    const auto out = dir_ / "r.tamr";
    ASSERT_EQ(tamr("-q compress " + nrrd.string() + " -o " + out.string() + " --rank 6").status, 0);
    // The CPU reference always works; the GL path needs EGL (Mesa llvmpipe in CI).
    const Result cpu = tamr("-q render " + out.string() + " -o " + (dir_ / "cpu.png").string() + " --size 64x48 --cpu --rank 4");
    ASSERT_EQ(cpu.status, 0) << cpu.err;
    EXPECT_EQ(test::read_bytes(dir_ / "cpu.png").substr(1, 3), "PNG");
    EXPECT_NE(cpu.out.find("CPU reference"), std::string::npos);
    const Result gl = tamr("-q render " + out.string() + " -o " + (dir_ / "gl.png").string() + " --size 64x48 --mode iso --iso 0.3");
    if (gl.status == 0) EXPECT_EQ(test::read_bytes(dir_ / "gl.png").substr(1, 3), "PNG");
    else EXPECT_NE(gl.err.find("EGL"), std::string::npos) << gl.err;  // no GL here: the reason, not a crash
    EXPECT_TRUE(gl.status == 0 || !gl_required()) << "TAMR_REQUIRE_GL=1 but the GL render failed: " << gl.err;
    const Result sl = tamr("-q slice " + out.string() + " --axis y --at 0.25 --level 1 -o " + (dir_ / "s.png").string());
    ASSERT_EQ(sl.status, 0) << sl.err;
    EXPECT_NE(sl.out.find("y = 4 of 17"), std::string::npos) << sl.out;
    expect_clear_error("render " + out.string() + " -o x.png --mode xray", "unknown render mode 'xray'");
    expect_clear_error("render " + out.string() + " -o x.png --size 0x10", "--size '0x10'");
    expect_clear_error("render " + out.string() + " -o x.png --camera 1,2", "camera '1,2'");
    expect_clear_error("render " + out.string() + " -o x.png --level 5", "--level 5 outside [0, 1]");
    expect_clear_error("slice " + out.string() + " -o x.png --axis w", "--axis w");
    expect_clear_error("render " + out.string() + " -o x.png --feature-scale 0.1", "records no LOD errors");
}

#endif

#if TAMR_WITH_GL
TEST_F(CliTest, RenderChoosesBricksByFeatureScaleAndDrawsThem) {
    const auto nrrd = dir_ / "f.nrrd";
    ASSERT_EQ(tamr("-q synth procedural --size 48,40,36 -o " + nrrd.string()).status, 0);
    const auto out = dir_ / "f.tamr";
    ASSERT_EQ(tamr("-q compress " + nrrd.string() + " -o " + out.string() + " --model global --brick 16 --border 3 --rank 8 "
                   "--lod-ranks 2,4,8").status, 0);
    const auto coarse = tamr("-q render " + out.string() + " -o " + (dir_ / "c.png").string() +
                             " --size 48x48 --cpu --feature-scale 1e9 --mode bricks");
    ASSERT_EQ(coarse.status, 0) << coarse.err;
    EXPECT_NE(coarse.out.find("feature scale 1e+09: 1 bricks; level 2 rank 2: 1;"), std::string::npos) << coarse.out;
    const auto fine = tamr("-q render " + out.string() + " -o " + (dir_ / "f.png").string() + " --size 48x48 --cpu --feature-scale 0");
    ASSERT_EQ(fine.status, 0) << fine.err;
    EXPECT_NE(fine.out.find("feature scale 0: 27 bricks; level 0 rank 8: 27;"), std::string::npos) << fine.out;
    expect_clear_error("render " + out.string() + " -o x.png --feature-scale 1 --rank 4", "no --rank with it");
    expect_clear_error("render " + out.string() + " -o x.png --feature-scale 1 --level 0", "give one of them");
    // A zoom path: a frame per step, statistics per frame, the selection refining as the camera
    // comes closer (Alg. 15's screen size).
    // The scale: what the root meets at its full rank (it does not at rank 2).
    const nlohmann::json j = nlohmann::json::parse(tamr("info " + out.string() + " --json").out);
    const double eps = j["levels"].back()["lod_errors"].back()["mean"].get<double>() * 1.0001;
    const auto stats = dir_ / "frames.csv";
    const auto path = tamr("-q render " + out.string() + " -o " + (dir_ / "z_%02d.png").string() + " --size 40x40 --cpu --feature-scale " +
                           std::to_string(eps) + " --path zoom --frames 4 --camera 0,10,9 --stats " + stats.string());
    ASSERT_EQ(path.status, 0) << path.err;
    for (int f = 0; f < 4; ++f) EXPECT_TRUE(std::filesystem::exists(dir_ / ("z_0" + std::to_string(f) + ".png"))) << f;
    std::istringstream lines(test::read_bytes(stats));
    std::string line;
    std::getline(lines, line);
    EXPECT_EQ(line, "frame,azimuth_deg,elevation_deg,distance,select_ms,decode_ms,upload_ms,render_ms,wait_ms,wanted,rendered,missing,"
                    "decoded,uploaded_bytes,cache_used,cache_slots,converged,coverage");
    std::vector<int> bricks;
    while (std::getline(lines, line)) {
        std::vector<std::string> fields;
        std::istringstream cells(line);
        for (std::string cell; std::getline(cells, cell, ',');) fields.push_back(cell);
        ASSERT_EQ(fields.size(), 18u) << line;
        bricks.push_back(std::stoi(fields[9]));  // wanted
        EXPECT_EQ(fields[16], "1") << line;      // converged
    }
    ASSERT_EQ(bricks.size(), 4u);
    EXPECT_LT(bricks.front(), bricks.back());
    expect_clear_error("render " + out.string() + " -o x.png --frames 3", "--frames needs -o with one %d-style field");
    expect_clear_error("render " + out.string() + " -o x%d.png --frames 3 --path spiral", "--path spiral");
}

#endif

#if TAMR_WITH_GL
TEST_F(CliTest, RenderReadsCameraTransferFunctionAndPathFiles) {
    const auto nrrd = dir_ / "p.nrrd";
    ASSERT_EQ(tamr("-q synth procedural --size 40,36,30 -o " + nrrd.string()).status, 0);
    const auto out = dir_ / "p.tamr";
    ASSERT_EQ(tamr("-q compress " + nrrd.string() + " -o " + out.string() + " --model global --brick 16 --border 3 --rank 8 "
                   "--lod-ranks 2,4,8").status, 0);
    std::ofstream(dir_ / "cam.json") << R"({"cameras": [{"name": "side", "azimuth_deg": 90, "elevation_deg": 0, "distance": 2.5}]})";
    std::ofstream(dir_ / "tf.json") << R"({"points": [[0, 0, 0, 0, 0], [0.5, 1, 0.5, 0, 0.3], [1, 1, 1, 1, 0.8]]})";
    std::ofstream(dir_ / "path.json") << R"({"keyframes": [{"time": 0, "azimuth_deg": 0}, {"time": 1, "azimuth_deg": 90, "distance": 1.5}]})";
    const std::string common = "-q render " + out.string() + " --size 40x32 --cpu --camera-file " + (dir_ / "cam.json").string() +
                               " --tf " + (dir_ / "tf.json").string();
    const Result one = tamr(common + " -o " + (dir_ / "one.png").string() + " --camera-name side");
    ASSERT_EQ(one.status, 0) << one.err;
    EXPECT_NE(one.out.find("levels by screen size"), std::string::npos) << one.out;
    const auto stats = dir_ / "path.csv";
    const Result path = tamr(common + " -o " + (dir_ / "k_%d.png").string() + " --path " + (dir_ / "path.json").string() +
                             " --frames 3 --stats " + stats.string());
    ASSERT_EQ(path.status, 0) << path.err;
    const std::string csv = test::read_bytes(stats);
    EXPECT_NE(csv.find("\n2,90.000,"), std::string::npos) << csv;  // the last frame at the last keyframe
    EXPECT_NE(csv.find("\n1,45.000,"), std::string::npos) << csv;
    // GL, out of core, when the machine has it: a budget of a few bricks still renders.
    const Result gl = tamr("-q render " + out.string() + " --size 40x32 --gpu-budget 2MiB --interactive --bricks-per-frame 2 --frames 2 -o " + (dir_ / "i_%d.png").string());
    if (gl.status == 0) EXPECT_NE(gl.out.find("brick cache"), std::string::npos) << gl.out;
    else EXPECT_NE(gl.err.find("EGL"), std::string::npos) << gl.err;
    EXPECT_TRUE(gl.status == 0 || !gl_required()) << "TAMR_REQUIRE_GL=1 but the GL render failed: " << gl.err;
    expect_clear_error("render " + out.string() + " -o x.png --gpu-budget lots", "--gpu-budget 'lots'");
    expect_clear_error("render " + out.string() + " -o x.png --upload disk", "--upload disk");
    expect_clear_error("render " + out.string() + " -o x.png --camera-file " + (dir_ / "cam.json").string() + " --camera-name top",
                       "no camera 'top' (it has: side)");
    expect_clear_error("render " + out.string() + " -o x.png --camera-file " + (dir_ / "none.json").string(), "cannot read");
    expect_clear_error("render " + out.string() + " -o x.png --tf " + (dir_ / "cam.json").string(), "expected 'points' or 'preset'");
}

#endif

TEST_F(CliTest, DemoCompressesExtractsAndRendersThreeFeatureScales) {
    const auto images = dir_ / "demo";
    const Result r = tamr("-q demo --size 40 --rank 8 --images " + images.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("bytes per voxel"), std::string::npos) << r.out;
    if (!TAMR_WITH_GL) {
        // Without the renderers the demo says so and renders nothing.
        EXPECT_NE(r.out.find("TAMR_WITH_GL=ON"), std::string::npos) << r.out;
        EXPECT_FALSE(std::filesystem::exists(images / "demo_feature_scale1.png"));
        return;
    }
    EXPECT_NE(r.out.find("rendered at three feature scales"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("scale 0, 27 bricks"), std::string::npos) << r.out;  // 40^3 in 16^3 bricks: every leaf
    for (const char* k : {"1", "2", "3"})
        EXPECT_EQ(test::read_bytes(images / (std::string("demo_feature_scale") + k + ".png")).substr(1, 3), "PNG") << k;
}

}  // namespace tamr

namespace tamr {
namespace {

// Issue 18: bricks finish in any order on the pool; the container does not depend on it.
TEST(Reproducible, TheSameInputAndOptionsGiveTheSameBytesWhateverTheThreadCount) {
    test::TempDir dir;
    const auto synth = test::run_tamr(dir.path(), "-q synth procedural --size 70,60,50 -o " + (dir / "v.nrrd").string());
    ASSERT_EQ(synth.status, 0) << synth.err;
    for (const std::string options : {"--brick 16 --rank 6", "--model global --brick 16 --rank 8", "--psnr 40 --brick 16",
                                      "--model global --brick 16 --step 0.01"}) {
        std::string first;
        for (const int threads : {1, 3, 2}) {
            const auto out = dir / ("t" + std::to_string(threads) + ".tamr");
            const auto r = test::run_tamr(dir.path(), "-q compress " + (dir / "v.nrrd").string() + " -o " + out.string() + " " +
                                                          options + " --threads " + std::to_string(threads));
            ASSERT_EQ(r.status, 0) << options << "\n" << r.err;
            const std::string bytes = test::read_bytes(out);
            if (first.empty()) first = bytes;
            else EXPECT_TRUE(bytes == first) << options << ": --threads " << threads << " wrote other bytes than --threads 1";
        }
    }
    // Model 2 on a volume whose HOOI matrices are large enough for OpenBLAS to thread its
    // reductions (the eigenvectors differed in their last bits at 2 threads before they ran on one).
    const auto big = test::run_tamr(dir.path(), "-q synth procedural --size 256,256,256 -o " + (dir / "big.nrrd").string());
    ASSERT_EQ(big.status, 0) << big.err;
    std::string first;
    for (const int threads : {1, 2}) {
        const auto out = dir / ("big" + std::to_string(threads) + ".tamr");
        const auto r = test::run_tamr(dir.path(), "-q compress " + (dir / "big.nrrd").string() + " -o " + out.string() +
                                                      " --model global --threads " + std::to_string(threads));
        ASSERT_EQ(r.status, 0) << r.err;
        if (first.empty()) first = test::read_bytes(out);
        else EXPECT_TRUE(test::read_bytes(out) == first) << "model 2, 256^3: --threads 2 wrote other bytes than --threads 1";
    }
}

}  // namespace
}  // namespace tamr
