#pragma once
// The reference ray caster: plain C++ over a volume in memory, the definitions of
// render_types.hpp followed literally (front-to-back emission-absorption, Eq. 3.9, opacity
// corrected for the step, early termination; MIP; first-hit iso surface shaded by central
// differences; normals as colour). The GL renderer is tested against it.
#include <array>

#include "tamr/render/render_types.hpp"
#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// `volume` holds values normalized to [0, 1] (order 3, x fastest). Rows in parallel on the pool.
Image render_cpu(TensorView<const float> volume, const std::array<double, 3>& spacing, const RenderSettings& settings);

}  // namespace tamr
