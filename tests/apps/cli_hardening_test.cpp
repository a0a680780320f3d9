// What a careless or hostile user can type: every error is one line "tamr: error: ..." with exit
// status 2, nothing hangs, and no command ever writes over what it reads.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "tamr/config.hpp"
#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

using Outcome = test::CliOutcome;

class CliHardening : public ::testing::Test {
protected:
    // `timeout` guards the cases that once hung: a hang is exit 124, not a stuck test.
    Outcome tamr(const std::string& args) { return test::run_tamr(dir_.path(), args, 60); }
    // One line "tamr: error: ..." holding `fragment`, exit status 2.
    void expect_usage_error(const std::string& args, const std::string& fragment) {
        const Outcome r = tamr(args);
        EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
        EXPECT_EQ(r.err.rfind("tamr: error: ", 0), 0u) << args << "\n" << r.err;
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
        EXPECT_NE(r.err.find(fragment), std::string::npos) << args << "\n" << r.err;
    }
    std::string at(const std::string& name) const { return (dir_ / name).string(); }
    // A 16^3 u8 raw volume and its container (model 1, small bricks).
    void make_container() {
        std::string bytes(16 * 16 * 16, '\0');
        for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>((i * 7) % 200);
        test::write_bytes(dir_ / "w.raw", bytes);
        const Outcome c = tamr("-q compress " + at("w.raw") + " --dims 16,16,16 --type u8 --brick 16 --rank 4 -o " + at("c.tamr"));
        ASSERT_EQ(c.status, 0) << c.err;
    }
    test::TempDir dir_;
};

TEST_F(CliHardening, ParserErrorsAreOneLineWithStatusTwo) {
    // CLI11's own errors once printed two lines with exit 104 to 114.
    expect_usage_error("info", "is required");
    expect_usage_error("compress a.raw", "is required");
    expect_usage_error("info a.raw --no-such-option", "--no-such-option");
    expect_usage_error("frobnicate", "subcommand is required");
    // --help and --version still print and succeed.
    EXPECT_EQ(tamr("--version").status, 0);
    EXPECT_EQ(tamr("compress --help").status, 0);
}

TEST_F(CliHardening, CountsHaveRangesAndMinusOneNeverWraps) {
    make_container();
    const std::string compress = "compress " + at("w.raw") + " --dims 16,16,16 --type u8 -o " + at("d.tamr");
    // --threads 100000 and -1 (2^64 - 1) once hung in the thread pool.
    expect_usage_error(compress + " --threads 100000", "--threads");
    expect_usage_error(compress + " --threads -1", "--threads");
    expect_usage_error(compress + " --threads 0", "--threads");
    // 0 and '' were silently the default.
    expect_usage_error(compress + " --rank 0", "--rank");
    expect_usage_error(compress + " --rank ''", "--rank");
    expect_usage_error(compress + " --brick 0", "--brick");
    expect_usage_error(compress + " --border -1", "--border");
    expect_usage_error(compress + " --seed -1", "negative");
    expect_usage_error("extract " + at("c.tamr") + " --rank 0 -o " + at("x.raw"), "--rank");
    expect_usage_error("extract " + at("c.tamr") + " --level -1 -o " + at("x.raw"), "--level");
    if (TAMR_WITH_GL) expect_usage_error("render " + at("c.tamr") + " --cpu --frames 0 -o " + at("x.png"), "--frames");
    expect_usage_error("bench decode --threads 5000", "--threads");
    EXPECT_FALSE(std::filesystem::exists(dir_ / "d.tamr"));
}

TEST_F(CliHardening, NonFiniteNumbersInAnyOptionAreRefused) {
    make_container();
    expect_usage_error("compress " + at("w.raw") + " --dims 16,16,16 --type u8 -o " + at("n.tamr") + " --psnr nan", "--psnr");
    expect_usage_error("compress " + at("w.raw") + " --dims 16,16,16 --type u8 -o " + at("n.tamr") + " --step inf", "--step");
    if (!TAMR_WITH_GL) return;  // the renderers' options below
    const std::string render = "render " + at("c.tamr") + " --cpu --size 16x16 -o " + at("r.png");
    // The CPU ray caster once looped forever on these; GL drew a blank image with exit 0.
    for (const std::string camera : {"inf,0,2", "nan,0,2", "0,nan,2", "0,0,inf", "0,0,1e999", "0,0,1e300"})
        expect_usage_error(render + " --camera " + camera, "camera");
    expect_usage_error(render + " --iso nan --mode iso", "--iso");
    expect_usage_error(render + " --clip-plane nan,0,0,0", "clip");
    expect_usage_error(render + " --clip 0,0,0,nan,1,1", "clip");
    expect_usage_error(render + " --feature-scale inf", "--feature-scale");
    expect_usage_error(render + " --pixels-per-voxel nan", "--pixels-per-voxel");
    expect_usage_error("slice " + at("c.tamr") + " --at nan -o " + at("s.png"), "--at");
    EXPECT_FALSE(std::filesystem::exists(dir_ / "r.png"));
    // A finite camera still renders.
    EXPECT_EQ(tamr("-q " + render + " --camera 30,20,2.2").status, 0);
}

TEST_F(CliHardening, AnOutputThatIsAnInputIsRefusedAndTheInputKept) {
    make_container();
    const std::string raw = test::read_bytes(dir_ / "w.raw"), container = test::read_bytes(dir_ / "c.tamr");
    std::filesystem::create_symlink(dir_ / "w.raw", dir_ / "link.tamr");
    std::filesystem::create_hard_link(dir_ / "c.tamr", dir_ / "hard.png");
    const std::string raw_in = at("w.raw") + " --dims 16,16,16 --type u8";
    expect_usage_error("compress " + raw_in + " -o " + at("w.raw"), "is the input");
    expect_usage_error("compress " + raw_in + " -o " + at("link.tamr"), "is the input");
    expect_usage_error("compress " + raw_in + " -o " + dir_.path().string() + "/./w.raw", "is the input");
    if (TAMR_WITH_GL) {
        expect_usage_error("render " + at("c.tamr") + " --cpu -o " + at("c.tamr"), "is the input");
        expect_usage_error("render " + at("c.tamr") + " --cpu -o " + at("hard.png"), "is the input");
        expect_usage_error("slice " + at("c.tamr") + " -o " + at("c.tamr"), "is the input");
    }
    expect_usage_error("convert " + raw_in + " " + at("w.raw"), "is the input");
    expect_usage_error("convert " + raw_in + " " + at("w.nhdr"), "is the input");  // its data file is w.raw
    expect_usage_error("extract " + at("c.tamr") + " -o " + at("c.tamr"), "is the input");
    expect_usage_error("decompose " + raw_in + " --rank 2 -o " + at("w.raw"), "is the input");
    EXPECT_EQ(test::read_bytes(dir_ / "w.raw"), raw);
    EXPECT_EQ(test::read_bytes(dir_ / "c.tamr"), container);
}

TEST_F(CliHardening, PercentAndStarInInputNamesAreJustCharacters) {
    make_container();
    std::filesystem::create_directories(dir_ / "dir50%");
    std::filesystem::copy_file(dir_ / "w.raw", dir_ / "dir50%" / "x%n%s.raw");
    // Once SIGSEGV (the name was a printf format) or an allocation without bound.
    const Outcome r = tamr("info " + at("dir50%/x%n%s.raw") + " --dims 16,16,16 --type u8 --json");
    EXPECT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("\"dims\""), std::string::npos) << r.out;
    expect_usage_error("info '" + at("a*b.nrrd") + "'", "no such file");
    expect_usage_error("info '" + at("p%%.tif") + "'", "no such file");
}

TEST_F(CliHardening, ACorruptContainerIsNotARawVolume) {
    make_container();
    std::string bytes = test::read_bytes(dir_ / "c.tamr");
    bytes[0] = 'X';
    test::write_bytes(dir_ / "bad.tamr", bytes);
    expect_usage_error("info " + at("bad.tamr"), "not a tamr container");
    expect_usage_error("extract " + at("bad.tamr") + " -o " + at("x.raw"), "bad magic");
}

TEST_F(CliHardening, AQuantizationThatWouldChangeNothingIsRefused) {
    make_container();
    // Model 2's bases are float32: U:8lin was recorded by info and changed no byte.
    expect_usage_error("compress " + at("w.raw") + " --dims 16,16,16 --type u8 --model global --brick 8 --border 2 --rank 4 "
                       "--quant 'U:8lin B:8logs+' -o " + at("g.tamr"),
                       "no effect with --model global");
    EXPECT_FALSE(std::filesystem::exists(dir_ / "g.tamr"));
    // The core part alone is what model 2 uses.
    const Outcome ok = tamr("-q compress " + at("w.raw") + " --dims 16,16,16 --type u8 --model global --brick 8 --border 2 --rank 4 "
                            "--lod-ranks 2,4 --quant B:16log -o " + at("g.tamr"));
    EXPECT_EQ(ok.status, 0) << ok.err;
}

TEST_F(CliHardening, AnOddModelOneBrickAndABadMemoryBudgetAreRefused) {
    make_container();
    const std::string input = at("w.raw") + " --dims 16,16,16 --type u8 ";
    // An odd inner edge (15 - 2 x 2 = 11) would pair slices across brick rows.
    expect_usage_error("compress " + input + "--brick 15 --rank 4 -o " + at("odd.tamr"), "is odd");
    EXPECT_FALSE(std::filesystem::exists(dir_ / "odd.tamr"));
    expect_usage_error("compress " + input + "--memory 0 -o " + at("m.tamr"), "--memory '0'");
    expect_usage_error("compress " + input + "--memory lots -o " + at("m.tamr"), "--memory 'lots'");
    // No bound, and a budget of one brick column (tiles), write the container the default does.
    for (const char* budget : {"none", "1KiB"}) {
        const Outcome r = tamr("-q compress " + input + "--brick 16 --rank 4 --memory " + budget + " -o " + at("m.tamr"));
        ASSERT_EQ(r.status, 0) << budget << "\n" << r.err;
        EXPECT_EQ(test::read_bytes(dir_ / "m.tamr"), test::read_bytes(dir_ / "c.tamr")) << budget;
    }
}

TEST_F(CliHardening, ClampUsesTheFiniteRangeAndHugeValuesAreRefused) {
    // A float volume with one +Inf, one -Inf and one NaN among values in [1, 2].
    Tensor<float> v(Shape{16, 16, 16});
    for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = 1.f + float(i % 17) / 16.f;
    v.data()[5] = std::numeric_limits<float>::infinity();
    v.data()[77] = -std::numeric_limits<float>::infinity();
    v.data()[300] = std::numeric_limits<float>::quiet_NaN();
    write_raw(dir_ / "f.raw", v.view(), DType::f32);
    const std::string in = at("f.raw") + " --dims 16,16,16 --type f32";
    const Outcome c = tamr("-q convert " + in + " --nonfinite clamp " + at("c.raw"));
    ASSERT_EQ(c.status, 0) << c.err;
    const Tensor<float> back = read_raw(dir_ / "c.raw", v.shape(), DType::f32);
    EXPECT_EQ(back.data()[5], 2.f);    // +Inf: the finite maximum, not FLT_MAX
    EXPECT_EQ(back.data()[77], 1.f);   // -Inf: the finite minimum
    EXPECT_EQ(back.data()[300], 1.f);  // NaN: 0 clamped into [1, 2]
    EXPECT_EQ(back.data()[6], v.data()[6]);
    // Finite values beyond 1e30: float sums of squares overflow (once RMSE 5e28, or LAPACK errors).
    v.data()[5] = 3e38f;
    write_raw(dir_ / "h.raw", v.view(), DType::f32);
    expect_usage_error("compress " + at("h.raw") + " --dims 16,16,16 --type f32 --nonfinite clamp -o " + at("h.tamr"), "beyond +-1e30");
}

}  // namespace
}  // namespace tamr
