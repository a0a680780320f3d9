// End-to-end tests of the tamr executable: bad input gives one clear line on stderr and an
// exit status in [1, 128); a decomposition's JSON and model file are checked by value.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "support/planted.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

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
    std::filesystem::path dir_;
    Tensor<float> volume_;
};

TEST_F(CliTest, VersionAndHelp) {
    const Result v = tamr("--version");
    EXPECT_EQ(v.status, 0);
    EXPECT_NE(v.out.find("tamr 0."), std::string::npos);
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

}  // namespace
}  // namespace tamr
