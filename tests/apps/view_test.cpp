// tamr view end to end, under Xvfb with Mesa llvmpipe: screenshots of every mode that match
// `tamr render` of the same camera, scripted input that changes the picture, and clear messages
// for a missing file, a file that is not a container, and a machine without a display.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tamr/render/render_types.hpp"

namespace tamr {
namespace {

struct Outcome {
    int status = -1;
    std::string out, err;
};

class ViewTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() / ("tamr_view_test_" + std::to_string(::getpid())));
        std::filesystem::create_directories(*dir_);
        volume_ = (*dir_ / "v.tamr").string();
        const std::string synth = std::string(TAMR_EXECUTABLE) + " -q synth procedural --size 40,36,32 -o " + (*dir_ / "v.nrrd").string();
        const std::string compress = std::string(TAMR_EXECUTABLE) + " -q compress " + (*dir_ / "v.nrrd").string() + " -o " + volume_ +
                                     " --model global --brick 16 --border 3 --rank 8 --lod-ranks 2,4,8";
        ASSERT_EQ(std::system(synth.c_str()), 0);
        ASSERT_EQ(std::system(compress.c_str()), 0);
    }
    static void TearDownTestSuite() {
        std::filesystem::remove_all(*dir_);
        delete dir_;
    }

    static Outcome run(const std::string& command) {
        const auto out = *dir_ / "stdout", err = *dir_ / "stderr";
        const int raw = std::system((command + " >" + out.string() + " 2>" + err.string()).c_str());
        Outcome r;
        r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 1000;
        std::stringstream o, e;
        o << std::ifstream(out).rdbuf();
        e << std::ifstream(err).rdbuf();
        r.out = o.str(), r.err = e.str();
        return r;
    }
    // The viewer in a virtual X server (what CI has); skipped where xvfb-run is missing. Each
    // test process looks for a free display from its own number up, and tries again when two
    // servers raced for one (ctest runs tests side by side).
    static Outcome view(const std::string& args) {
        // Leak checking off in this process only: Mesa's GLX driver dlopens a module that leaves two
        // 56-byte blocks and is unloaded before the check, so they cannot be suppressed by name.
        // The renderer it drives is leak-checked by the render tests (EGL) under ASan.
        const std::string command = "ASAN_OPTIONS=${ASAN_OPTIONS:-}:detect_leaks=0 xvfb-run -a -n " +
                                    std::to_string(100 + ::getpid() % 800) + " -s '-screen 0 640x480x24' " +
                                    std::string(TAMR_EXECUTABLE) + " view " + volume_ + " " + args;
        Outcome r;
        for (int attempt = 0; attempt < 3; ++attempt) {
            r = run(command);
            if (r.err.find("Xvfb failed to start") == std::string::npos) break;
        }
        return r;
    }
    static bool have_xvfb() { return std::system("command -v xvfb-run >/dev/null 2>&1") == 0; }
    static std::string at(const std::string& name) { return (*dir_ / name).string(); }
    // Mean absolute difference per channel in 1/255 steps.
    static double difference(const Image& a, const Image& b) {
        EXPECT_EQ(a.rgba.size(), b.rgba.size());
        double sum = 0;
        for (std::size_t i = 0; i < std::min(a.rgba.size(), b.rgba.size()); ++i) sum += std::abs(double(a.rgba[i]) - double(b.rgba[i]));
        return sum / double(std::max<std::size_t>(1, a.rgba.size()));
    }
    static std::filesystem::path* dir_;
    static std::string volume_;
};

std::filesystem::path* ViewTest::dir_ = nullptr;
std::string ViewTest::volume_;

// TAMR_REQUIRE_GL=1 (make test, .ci/run): a missing xvfb-run fails instead of skipping.
#define REQUIRE_XVFB()                                                                                   \
    if (!have_xvfb()) {                                                                                  \
        const char* required = std::getenv("TAMR_REQUIRE_GL");                                           \
        if (required && std::string(required) == "1") FAIL() << "TAMR_REQUIRE_GL=1 but xvfb-run is missing"; \
        GTEST_SKIP() << "xvfb-run is not installed (scripts/setup.sh installs xvfb)";                    \
    }

TEST_F(ViewTest, AScreenshotIsTheRenderOfTheSameCamera) {
    REQUIRE_XVFB();
    const std::string camera = " --camera 40,25,2.2 --tf hot";
    const Outcome v = view("--size 96x80 --screenshot " + at("view.png") + " --frames 3" + camera);
    ASSERT_EQ(v.status, 0) << v.err;
    EXPECT_NE(v.out.find("view.png (96x80"), std::string::npos) << v.out;
    const Outcome r = run(std::string(TAMR_EXECUTABLE) + " -q render " + volume_ + " -o " + at("render.png") + " --size 96x80" + camera);
    ASSERT_EQ(r.status, 0) << r.err;
    const Image a = read_png(at("view.png")), b = read_png(at("render.png"));
    ASSERT_EQ(a.width, 96u);
    ASSERT_EQ(a.height, 80u);
    EXPECT_GT(a.coverage(), 0.2);  // not blank
    // One renderer, one camera: the same picture (the GL of the window and of EGL may round apart).
    EXPECT_LT(difference(a, b), 1.0);
}

TEST_F(ViewTest, EveryModeAndScriptedInputChangeThePicture) {
    REQUIRE_XVFB();
    const Outcome v = view("--size 96x80 --tf grey --do 'screenshot=" + at("dvr.png") + "; mode=mip; screenshot=" + at("mip.png") +
                       "; mode=iso; iso=0.4; screenshot=" + at("iso.png") + "; mode=normals; screenshot=" + at("normals.png") +
                       "; mode=dvr; rank=2; screenshot=" + at("rank2.png") + "; tf=hot; screenshot=" + at("hot.png") +
                       "; orbit=80,0; frames=2; screenshot=" + at("turned.png") + "; mode=bricks; screenshot=" + at("bricks.png") +
                       "; mode=dvr; shading=on; screenshot=" + at("shaded.png") + "; quit'");
    ASSERT_EQ(v.status, 0) << v.err;
    std::vector<Image> images;
    for (const char* name : {"dvr", "mip", "iso", "normals", "rank2", "hot", "turned", "bricks", "shaded"}) {
        images.push_back(read_png(at(std::string(name) + ".png")));
        EXPECT_GT(images.back().coverage(), 0.1) << name;
    }
    for (std::size_t i = 0; i < 4; ++i)
        for (std::size_t j = i + 1; j < 4; ++j) EXPECT_GT(difference(images[i], images[j]), 1.0) << i << " vs " << j;
    EXPECT_GT(difference(images[0], images[4]), 0.2);  // the rank slider: every brick at rank 2
    EXPECT_GT(difference(images[4], images[5]), 2.0);  // the preset
    EXPECT_GT(difference(images[5], images[6]), 2.0);  // a mouse-like orbit
    EXPECT_GT(difference(images[6], images[7]), 0.2);  // the brick overlay
    EXPECT_GT(difference(images[6], images[8]), 1.0);  // dvr shading
}

TEST_F(ViewTest, BadInputGivesAClearMessage) {
    const std::string tamr = TAMR_EXECUTABLE;
    const Outcome missing = run(tamr + " view " + at("nothing.tamr"));
    EXPECT_GT(missing.status, 0);
    EXPECT_LT(missing.status, 128);
    EXPECT_NE(missing.err.find("no such file"), std::string::npos) << missing.err;
    const Outcome not_tamr = run(tamr + " view " + at("v.nrrd"));
    EXPECT_GT(not_tamr.status, 0);
    EXPECT_LT(not_tamr.status, 128);
    EXPECT_NE(not_tamr.err.find("is not a .tamr container"), std::string::npos) << not_tamr.err;
    const Outcome script = run(tamr + " view " + volume_ + " --do 'spin=3'");
    EXPECT_NE(script.err.find("unknown viewer action 'spin'"), std::string::npos) << script.err;
    // No display at all: the reason, not a crash.
    const Outcome headless = run("env -u DISPLAY -u WAYLAND_DISPLAY " + tamr + " view " + volume_ + " --screenshot " + at("x.png"));
    EXPECT_GT(headless.status, 0);
    EXPECT_LT(headless.status, 128);
    EXPECT_NE(headless.err.find("needs a display"), std::string::npos) << headless.err;
}

}  // namespace
}  // namespace tamr
