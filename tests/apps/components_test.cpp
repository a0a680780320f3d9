// Optional components (CMakeLists.txt): where one is built its command or format works; where
// it is not, using it fails with one line that names the CMake option building it, exit 2.
#include <gtest/gtest.h>

#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"
#include "tamr/config.hpp"
#include "tamr/core/error.hpp"
#include "tamr/image/image.hpp"

namespace tamr {
namespace {

using test::run_tamr;

// `args` works where `built`, else fails naming `option`.
void expect_component(const test::TempDir& dir, bool built, const std::string& args, const std::string& option) {
    const auto r = run_tamr(dir.path(), args);
    if (built) {
        EXPECT_EQ(r.status, 0) << args << "\n" << r.err;
    } else {
        EXPECT_EQ(r.status, 2) << args;
        EXPECT_NE(r.err.find("-D" + option + "=ON"), std::string::npos) << args << "\n" << r.err;
        EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "one line: " << r.err;
    }
}

class Components : public ::testing::Test {
protected:
    void SetUp() override {
        const auto r = run_tamr(dir_.path(), "-q synth procedural --size 12,10,8 -o " + (dir_ / "v.nrrd").string());
        ASSERT_EQ(r.status, 0) << r.err;
    }
    test::TempDir dir_;
};

TEST_F(Components, RenderAndViewNameTheirOptions) {
    ASSERT_EQ(run_tamr(dir_.path(), "-q compress " + (dir_ / "v.nrrd").string() + " -o " + (dir_ / "v.tamr").string()).status, 0);
    expect_component(dir_, TAMR_WITH_GL, "-q render " + (dir_ / "v.tamr").string() + " -o " + (dir_ / "r.png").string() + " --size 32x24 --cpu",
                     "TAMR_WITH_GL");
    if (!TAMR_WITH_VIEWER) {
        // (the viewer itself is tested under Xvfb in view_test.cpp)
        const auto r = run_tamr(dir_.path(), "view " + (dir_ / "v.tamr").string());
        EXPECT_EQ(r.status, 2);
        EXPECT_NE(r.err.find("-DTAMR_WITH_VIEWER=ON"), std::string::npos) << r.err;
        if (!TAMR_WITH_GL) EXPECT_NE(r.err.find("-DTAMR_WITH_GL=ON"), std::string::npos) << r.err;  // both options
    }
    // Listed in --help either way.
    const auto help = run_tamr(dir_.path(), "--help");
    EXPECT_NE(help.out.find("render"), std::string::npos);
    EXPECT_NE(help.out.find("view"), std::string::npos);
}

TEST_F(Components, TiffHdf5ZfpAndGzipInputsNameTheirOptions) {
    expect_component(dir_, TAMR_WITH_TIFF, "-q convert " + (dir_ / "v.nrrd").string() + " " + (dir_ / "v.tif").string(), "TAMR_WITH_TIFF");
    if (!TAMR_WITH_TIFF) {
        test::write_bytes(dir_ / "w.tif", "II*\0");
        expect_component(dir_, false, "info " + (dir_ / "w.tif").string(), "TAMR_WITH_TIFF");
    }
    if (!TAMR_WITH_HDF5) {
        test::write_bytes(dir_ / "d.h5", "\x89HDF\r\n");
        expect_component(dir_, false, "info " + (dir_ / "d.h5").string() + ":/volume", "TAMR_WITH_HDF5");
    }
    if (!TAMR_WITH_ZFP) {
        test::write_bytes(dir_ / "z_4x4x4_float32.zfp", std::string(64, '\0'));
        expect_component(dir_, false, "info " + (dir_ / "z_4x4x4_float32.zfp").string(), "TAMR_WITH_ZFP");
    }
    if (!TAMR_WITH_ZLIB) {
        test::write_bytes(dir_ / "g.nrrd", "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n\x1f\x8b");
        expect_component(dir_, false, "convert " + (dir_ / "g.nrrd").string() + " " + (dir_ / "g.raw").string(), "TAMR_WITH_ZLIB");
    }
}

TEST_F(Components, TheCoreWorksWithoutAnyComponent) {
    // Compress, extract, evaluate: what every build does.
    const std::string v = (dir_ / "v.nrrd").string(), c = (dir_ / "v.tamr").string();
    ASSERT_EQ(run_tamr(dir_.path(), "-q compress " + v + " -o " + c + " --psnr 40 --brick 8").status, 0);
    ASSERT_EQ(run_tamr(dir_.path(), "-q extract " + c + " -o " + (dir_ / "x.nrrd").string() + " --level 1").status, 0);
    const auto e = run_tamr(dir_.path(), "-q eval levels " + c + " " + v + " --ranks 4 --levels 1");
    EXPECT_EQ(e.status, 0) << e.err;
    EXPECT_NE(e.out.find("psnr_db"), std::string::npos);
}

TEST(ComponentsImage, PngWritesWhereBuiltAndNamesItsOptionElsewhere) {
    test::TempDir dir;
    Image image{3, 2, std::vector<std::uint8_t>(24, 200)};
    const std::string path = (dir / "i.png").string();
    EXPECT_EQ(png_supported(), bool(TAMR_WITH_PNG));
    if (TAMR_WITH_PNG) {
        write_png(path, image);
        const Image back = read_png(path);
        EXPECT_EQ(back.width, 3u);
        EXPECT_EQ(back.rgba, image.rgba);
    } else {
        try {
            write_png(path, image);
            FAIL() << "wrote a PNG without PNG support";
        } catch (const Unsupported& e) {
            EXPECT_NE(std::string(e.what()).find("TAMR_WITH_PNG=ON"), std::string::npos);
        }
        EXPECT_FALSE(std::filesystem::exists(path));
    }
}

}  // namespace
}  // namespace tamr
