#pragma once
// What tamr view shows and how input changes it, without a window (so it can be tested and
// scripted): the render settings, the brick choice, the transfer function being edited, camera
// bookmarks and the slice; mouse and key motions as camera changes; and the scripted actions of
// `tamr view --do "rank=4; tf=hot; screenshot=a.png"`, which go through the same functions as
// the panels and the mouse.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "tamr/render/lod_selection.hpp"
#include "tamr/render/render_files.hpp"
#include "tamr/render/render_types.hpp"

namespace tamr {

struct ViewerState {
    RenderSettings settings;
    LodOptions lod;                ///< by rank (stored) unless the user picks otherwise
    TransferFunctionFile tf;       ///< what the editor edits; settings.tf is its table
    bool show_bricks = false;      ///< the brick overlay (Fig. 6.10)
    Camera home;                   ///< what "reset view" returns to
    std::vector<NamedCamera> bookmarks;
    // The 2D slice view.
    bool show_slice = false;
    int slice_axis = 2;            ///< 0 x, 1 y, 2 z
    float slice_at = 0.5f;         ///< position along the axis, 0..1
    int slice_level = 0;
    /// settings.tf from tf (after an edit).
    void update_tf() { settings.tf = tf.table(); }
};

/// Left drag: the camera orbits, `degrees_per_pixel` per pixel (elevation kept within +-89).
void orbit(Camera& camera, double dx_pixels, double dy_pixels, double degrees_per_pixel = 0.4);
/// Right or middle drag: the target moves in the view plane, a full viewport height moving it
/// by the visible height at the target's distance.
void pan(Camera& camera, double dx_pixels, double dy_pixels, double viewport_height);
/// Wheel: each step brings the camera 10% closer (negative: farther), distance kept in [0.05, 50].
void zoom(Camera& camera, double steps);

/// One scripted action, "key=value" (or a bare key such as "reset").
struct ViewerAction {
    std::string key, value;
};
/// Splits "a=1; b=2" at ';' (spaces trimmed, empty parts skipped). Throws InvalidArgument for
/// an unknown key, listing the known ones.
std::vector<ViewerAction> parse_viewer_actions(const std::string& script);
/// Applies an action to the state: rank=K, feature-scale=E, level=L, tf=PRESET|FILE.json,
/// opacity=S, mode=dvr|mip|iso|normals|bricks, shading=on|off, iso=V, camera=az,el,dist, orbit=dx,dy,
/// pan=dx,dy, zoom=steps, clip=..., clip-plane=..., bookmark=NAME, restore=NAME, reset,
/// slice=x|y|z|off, slice-at=V. The loop's own actions (frames=N, screenshot=PATH, capture=PATH:
/// the window with its panels, quit) are not
/// state: false for those, true when applied. Throws InvalidArgument for a bad value.
bool apply_viewer_action(ViewerState& state, const ViewerAction& action);

}  // namespace tamr
