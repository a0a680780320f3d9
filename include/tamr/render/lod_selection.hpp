#pragma once
// Level-of-detail selection (Sec. 6.3, Alg. 15). By feature scale: from the root down, a brick
// is used as it is when the target error eps (the user's feature scale) is met at the smallest
// LOD rank, or met at its full rank while it is small on the screen; otherwise it is refined
// into its children, down to the leaves. Each chosen brick gets the smallest LOD rank whose
// stored error meets eps (its stored rank when none does); this needs a model-2 container
// (model 1 records no LOD errors). By rank (the thesis's rank slider, both models): every brick
// at rank K, refined until it is small on the screen. By level: every brick of one level.
// With a view, bricks outside the view frustum, the clip box or the clip plane are culled.
// Refinement goes coarse levels first (and larger errors first within a level), so a render
// budget spreads the detail over the whole view instead of spending it on one corner.
#include <cstdint>
#include <vector>

#include "tamr/render/render_types.hpp"
#include "tamr/store/container.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

struct LodChoice {
    BrickId brick;
    std::uint32_t rank = 0;
};

struct LodOptions {
    double feature_scale = 0;  ///< eps, in the volume's value units (an RMSE)
    enum class By { feature_scale, rank, level };
    By by = By::feature_scale;
    std::size_t rank = 0;      ///< By::rank and By::level: K for every brick (0: the stored rank)
    std::size_t level = 0;     ///< By::level: the octree level
    /// With a view: a brick whose inner edge covers fewer pixels than this many voxels counts as
    /// small (Alg. 15's screen-size test); without one, only the error decides.
    double pixels_per_voxel = 1.0;
    std::size_t max_bricks = 1 << 20;  ///< render budget: refinement stops when it would exceed it
    bool cull = true;                  ///< with a view: drop bricks it cannot see
};

/// The chosen bricks; their inner regions tile the volume exactly once (without a view or
/// culling; culled bricks are left out). Throws InvalidArgument for a feature scale on a
/// container without LOD errors, a negative scale or a level outside the octree.
std::vector<LodChoice> select_lod(const ContainerReader& reader, const LodOptions& options, const RenderSettings* view = nullptr);

/// The full-resolution volume the selection shows: every chosen brick decoded at its rank and,
/// at coarser levels, trilinearly interpolated over its inner region (the LOD errors'
/// definition, so the stored errors are the errors of this volume).
Tensor<float> compose_lod(const ContainerReader& reader, const std::vector<LodChoice>& choices);

/// A brick box edge on the screen: pixels (y from the top) and its colour.
struct ScreenLine {
    std::array<float, 2> a, b;
    std::array<float, 3> rgb;
};
/// The chosen bricks' box edges as the camera of `settings` sees them (edges behind the camera
/// left out), coloured by rank: red the fewest of the selection, blue more, green the most
/// (Fig. 6.10). What draw_brick_boxes draws and the viewer's overlay shows.
std::vector<ScreenLine> brick_box_lines(const ContainerReader& reader, const std::vector<LodChoice>& choices,
                                        const RenderSettings& settings);

/// Draws the chosen bricks' boxes (brick_box_lines) over an image rendered with the same
/// settings and volume.
void draw_brick_boxes(Image& image, const ContainerReader& reader, const std::vector<LodChoice>& choices,
                      const RenderSettings& settings);

}  // namespace tamr
