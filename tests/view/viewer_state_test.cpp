// The viewer's state changes: mouse motions on the camera and the scripted actions.
#include "tamr/view/viewer_state.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(ViewerInput, DragsOrbitPanAndTheWheelZooms) {
    Camera c;
    c.azimuth_deg = 10, c.elevation_deg = 20, c.distance = 2;
    orbit(c, -50, 25, 0.4);
    EXPECT_DOUBLE_EQ(c.azimuth_deg, 30);
    EXPECT_DOUBLE_EQ(c.elevation_deg, 30);
    orbit(c, 0, 1000);
    EXPECT_DOUBLE_EQ(c.elevation_deg, 89);  // never over the pole
    zoom(c, 1);
    EXPECT_NEAR(c.distance, 1.8, 1e-12);
    zoom(c, -2);
    EXPECT_NEAR(c.distance, 1.8 / 0.81, 1e-12);
    Camera p;
    p.azimuth_deg = 0, p.elevation_deg = 0, p.distance = 2, p.fov_deg = 30;
    // Looking down -z from +z: a drag to the right moves the target left (-x), the scene follows the mouse.
    pan(p, 100, 0, 200);
    const double half_height = 2 * std::tan(15 * M_PI / 180);  // visible half height at the target
    EXPECT_NEAR(p.target[0], -half_height, 1e-9);
    EXPECT_NEAR(p.target[1], 0, 1e-12);
    pan(p, 0, 100, 200);
    EXPECT_NEAR(p.target[1], half_height, 1e-9);
    EXPECT_NEAR(p.target[2], 0, 1e-12);
}

TEST(ViewerInput, ActionsChangeTheStateOrSayWhatIsWrong) {
    ViewerState s;
    s.tf.preset = "grey";
    s.update_tf();
    const auto actions = parse_viewer_actions(" rank=4; tf=hot ;mode=bricks; bookmark=a; orbit=10,0; frames=3; restore=a; ; quit");
    ASSERT_EQ(actions.size(), 8u);
    for (const ViewerAction& a : actions) {
        const bool state = apply_viewer_action(s, a);
        EXPECT_EQ(state, a.key != "frames" && a.key != "quit") << a.key;
        if (a.key == "orbit") EXPECT_NE(s.settings.camera.azimuth_deg, s.bookmarks[0].camera.azimuth_deg);
    }
    EXPECT_EQ(s.lod.by, LodOptions::By::rank);
    EXPECT_EQ(s.lod.rank, 4u);
    EXPECT_EQ(s.settings.tf.table, TransferFunction::preset("hot").table);
    EXPECT_TRUE(s.show_bricks);
    EXPECT_EQ(s.settings.mode, RenderMode::dvr);
    EXPECT_EQ(s.settings.camera.azimuth_deg, s.bookmarks[0].camera.azimuth_deg);  // restored
    apply_viewer_action(s, {"feature-scale", "0.25"});
    EXPECT_EQ(s.lod.by, LodOptions::By::feature_scale);
    EXPECT_EQ(s.lod.feature_scale, 0.25);
    apply_viewer_action(s, {"opacity", "0.5"});
    EXPECT_FLOAT_EQ(s.settings.tf.table[255][3], 0.5f * TransferFunction::preset("hot").table[255][3]);
    apply_viewer_action(s, {"level", "1"});
    EXPECT_EQ(s.lod.by, LodOptions::By::level);
    apply_viewer_action(s, {"shading", "on"});
    EXPECT_TRUE(s.settings.shading);
    EXPECT_THROW(apply_viewer_action(s, {"shading", "maybe"}), InvalidArgument);
    apply_viewer_action(s, {"slice", "y"});
    EXPECT_TRUE(s.show_slice);
    EXPECT_EQ(s.slice_axis, 1);
    EXPECT_THROW(parse_viewer_actions("rank=4; spin=3"), InvalidArgument);
    EXPECT_THROW(apply_viewer_action(s, {"rank", "four"}), InvalidArgument);
    EXPECT_THROW(apply_viewer_action(s, {"tf", "plaid"}), InvalidArgument);
    EXPECT_THROW(apply_viewer_action(s, {"restore", "nowhere"}), InvalidArgument);
    EXPECT_THROW(apply_viewer_action(s, {"iso", "2"}), InvalidArgument);
}

}  // namespace
}  // namespace tamr
