// The JSON files of the renderer and viewer: round trips, interpolation and clear errors.
#include "tamr/render/render_files.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"

namespace tamr {
namespace {

void write_text(const std::filesystem::path& p, const std::string& text) {
    std::ofstream(p) << text;
}

TEST(RenderFiles, CamerasRoundTripAndAreFoundByName) {
    test::TempDir dir;
    Camera a, b;
    a.azimuth_deg = 12, a.elevation_deg = -30, a.distance = 1.25, a.fov_deg = 40, a.target = {0.1, -0.2, 0.05};
    b.azimuth_deg = 200;
    write_cameras(dir / "c.json", {{"front", a}, {"back", b}});
    const auto back = read_cameras(dir / "c.json");
    ASSERT_EQ(back.size(), 2u);
    EXPECT_EQ(back[0].name, "front");
    EXPECT_EQ(back[0].camera.elevation_deg, -30);
    EXPECT_EQ(back[0].camera.target[1], -0.2);
    EXPECT_EQ(read_camera(dir / "c.json").azimuth_deg, 12);
    EXPECT_EQ(read_camera(dir / "c.json", "back").azimuth_deg, 200);
    try {
        read_camera(dir / "c.json", "side");
        FAIL();
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("front, back"), std::string::npos) << e.what();
    }
    write_text(dir / "bad.json", R"({"cameras": [{"distance": -1}]})");
    EXPECT_THROW(read_cameras(dir / "bad.json"), FormatError);
    write_text(dir / "broken.json", R"({"cameras": [)");
    EXPECT_THROW(read_cameras(dir / "broken.json"), FormatError);
    EXPECT_THROW(read_cameras(dir / "missing.json"), IoError);
}

TEST(RenderFiles, TransferFunctionsComeFromPointsOrPresets) {
    test::TempDir dir;
    TransferFunctionFile f;
    f.points = {{0.2f, {0, 0, 0, 0}}, {0.6f, {1, 0.5f, 0, 0.8f}}};
    f.opacity_scale = 0.5f;
    write_transfer_function(dir / "tf.json", f);
    const TransferFunction tf = transfer_function((dir / "tf.json").string());
    ASSERT_EQ(tf.table.size(), 256u);
    EXPECT_EQ(tf.table[0][3], 0.f);                       // constant below the first point
    EXPECT_NEAR(tf.table[255][0], 1.f, 1e-6);             // and above the last
    EXPECT_NEAR(tf.table[255][3], 0.4f, 1e-6);            // 0.8 x the opacity scale
    EXPECT_NEAR(tf.at(0.4f)[0], 0.5f, 0.01f);             // halfway between the points
    EXPECT_NEAR(tf.at(0.4f)[3], 0.2f, 0.01f);
    TransferFunctionFile p;
    p.preset = "bone";
    p.opacity_scale = 2;
    write_transfer_function(dir / "bone.json", p);
    const TransferFunction bone = transfer_function((dir / "bone.json").string());
    EXPECT_NEAR(bone.table[200][3], std::min(1.f, 2 * TransferFunction::preset("bone").table[200][3]), 1e-6);
    EXPECT_EQ(transfer_function("hot").table, TransferFunction::preset("hot").table);
    EXPECT_THROW(transfer_function_from_points({{0.6f, {0, 0, 0, 1}}, {0.2f, {0, 0, 0, 1}}}), InvalidArgument);
    EXPECT_THROW(transfer_function_from_points({{0.5f, {0, 0, 2, 1}}}), InvalidArgument);
    EXPECT_THROW(transfer_function_from_points({}), InvalidArgument);
    write_text(dir / "odd.json", R"({"points": [[0.5, 1, 1]]})");
    EXPECT_THROW(read_transfer_function(dir / "odd.json"), FormatError);
    write_text(dir / "order.json", R"({"points": [[0.5, 1, 1, 1, 1], [0.1, 0, 0, 0, 0]]})");
    EXPECT_THROW(read_transfer_function(dir / "order.json"), FormatError);
}

TEST(RenderFiles, CameraPathsInterpolateBetweenKeyframes) {
    test::TempDir dir;
    CameraPath path;
    Camera a, b;
    a.azimuth_deg = 0, a.distance = 2;
    b.azimuth_deg = 360, b.distance = 1, b.target = {0.2, 0, 0};
    path.times = {0, 4};
    path.cameras = {a, b};
    write_camera_path(dir / "p.json", path);
    const CameraPath back = read_camera_path(dir / "p.json");
    EXPECT_EQ(back.frame(0, 5).azimuth_deg, 0);
    EXPECT_EQ(back.frame(4, 5).azimuth_deg, 360);
    EXPECT_DOUBLE_EQ(back.frame(2, 5).azimuth_deg, 180);
    EXPECT_DOUBLE_EQ(back.at(1).distance, 1.75);
    EXPECT_DOUBLE_EQ(back.at(2).target[0], 0.1);
    EXPECT_EQ(back.at(-1).azimuth_deg, 0);  // clamped
    EXPECT_EQ(back.at(9).azimuth_deg, 360);
    write_text(dir / "still.json", R"({"keyframes": [{"time": 1}, {"time": 1}]})");
    EXPECT_THROW(read_camera_path(dir / "still.json"), FormatError);
    write_text(dir / "none.json", R"({"keyframes": []})");
    EXPECT_THROW(read_camera_path(dir / "none.json"), FormatError);
}

}  // namespace
}  // namespace tamr
