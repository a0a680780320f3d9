#pragma once
// Error-targeted quantization of a Tucker model with orthonormal factors (beyond the thesis;
// DESIGN.md, "Rate–distortion"; docs/decisions.md, "One quantization step"). With orthonormal
// factors the squared error of the core is the squared error of the brick (Parseval), so one
// uniform step for every core coefficient of every brick spends bits where they lower the error
// most; ranks follow from it (a mode keeps its slices up to the last non-zero code, less the
// trailing slices whose error reduction is worth less than their bits), and each
// factor column gets the step at which its error costs as much as the core's: step / ‖core
// slice‖ (an error e in column j of U_n adds ‖e‖²·‖B_j‖² to the brick's squared error).

#include <cstdint>

#include "tamr/codec/coefficient_coder.hpp"
#include "tamr/core/dtype.hpp"
#include "tamr/tucker/tucker_model.hpp"

namespace tamr {

struct StepQuantization {
    double step = 0;          ///< core step, in the volume's units; > 0 (0: not set)
    double factor_scale = 1;  ///< a factor column's step is factor_scale · step / ‖its core slice‖
    double deadzone = 0;      ///< codes round |x|/step - deadzone: 0 is plain rounding
    /// Rate–distortion optimized codes (optimize_core_codes) at λ = rdo · (ln 2 / 6) · step² per
    /// bit, the slope of uniform quantization; 0: codes are only rounded.
    double rdo = 0;
};

/// The rate–distortion mode's defaults of `tamr compress` (CompressOptions, `tamr eval rd`):
/// a dead zone of 0.1 step, rate–distortion optimized codes at weight 1 (docs/decisions.md).
inline constexpr double kCodedDeadzone = 0.1, kCodedRdo = 1;

/// Throws InvalidArgument, naming the field, unless the step and the factor scale are finite and
/// > 0, the dead zone in [0, 0.5) and rdo finite and >= 0. quantize_with_step and both builders
/// check with it before any work.
void check_step_quantization(const StepQuantization& s);

/// `s` as a build applies it to samples of `type`: no rate–distortion optimized codes at a step
/// below one unit of an integer type, where rounding to the type takes away most of the error
/// the codes would trade for bits (docs/decisions.md, "Rate–distortion optimized codes").
StepQuantization for_samples(StepQuantization s, DType type);

/// The step of octree level `level` in the rate–distortion mode: step · growth^level; with
/// coarse_cap > 0 (BrickedBuildOptions::coarse_step_cap, the error-bounded mode), levels 1 and
/// coarser at most coarse_cap · growth, no further growth (docs/decisions.md, "Coarse levels of
/// bounded files": before, min(step, coarse_cap) · growth^level left the embryo's level 2 at
/// 19.8 dB).
double coded_level_step(double step, double coarse_cap, double growth, std::size_t level);

/// The step of a factor column with exponent e: 2^(-e/4), correctly rounded to float and
/// computed without libm (the same floats on every platform).
float factor_step(std::uint8_t exponent);

/// Quantizes `model` (order 3; with factors: model 1, their columns orthonormal; without:
/// a model-2 core). Returns ranks {0, 0, 0} when every core code is zero (the brick is then
/// its mean to within the step). Throws InvalidArgument for a step that is not finite and > 0
/// or a code beyond kMaxCoefficientCode (a step far too fine for the values).
QuantizedTucker quantize_with_step(const TuckerModel<float>& model, const StepQuantization& q);

/// The model the codes stand for (no factors when q has none): core code c is c · step.
TuckerModel<float> dequantize(const QuantizedTucker& q, float step);

}  // namespace tamr
