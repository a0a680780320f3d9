#include "tamr/codec/brick_floor.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <span>
#include <tuple>
#include <vector>

#include "tamr/core/min_max.hpp"

namespace tamr {

void apply_floor(const BrickFloor& floor, float* voxels, std::size_t count) {
    if (!floor.active) return;
    const float limit = floor.limit(), value = floor.value;
    for (std::size_t i = 0; i < count; ++i) voxels[i] = voxels[i] < limit ? value : voxels[i];
}

BrickFloor choose_floor(TensorView<const float> original, TensorView<const float> decoded,
                        const std::array<std::array<std::size_t, 2>, 3>& inner, DType type) {
    assert(original.order() == 3 && original.shape() == decoded.shape());
    float lo = INFINITY, hi = -INFINITY;
    if (original.is_contiguous()) {
        std::tie(lo, hi) = min_max(std::span(original.data(), original.numel()));
    } else {
        for (std::size_t z = 0; z < original.dim(2); ++z)
            for (std::size_t y = 0; y < original.dim(1); ++y)
                for (std::size_t x = 0; x < original.dim(0); ++x) lo = std::min(lo, original(x, y, z)), hi = std::max(hi, original(x, y, z));
    }
    const double cap = (double(hi) - lo) / 4;
    // Margin k is half + k unit: for integer types whole units plus a half, so a margin falls
    // between two rounded values; for floats 1024 steps from 0 (0 only clamps the undershoot).
    const bool integer = !dtype_is_float(type);
    const double unit = integer ? std::max(1.0, std::ceil(cap / 1024)) : cap / 1024, half = integer ? 0.5 : 0.0;
    if (!std::isfinite(cap) || !(unit > 0)) return {};
    const std::size_t margins = std::min<std::size_t>(1024, std::size_t(cap / unit)) + 1;
    // The limits as the decoders compute them (BrickFloor::limit, in float).
    const auto floor_of = [&](std::size_t k) { return BrickFloor{true, lo, float(half + double(k) * unit)}; };
    // gain[k]: what snapping the inner voxels whose smallest snapping margin is k changes their
    // squared error by; the prefix sums are each margin's gain.
    std::vector<double> gain(margins, 0.0);
    std::vector<float> limits(margins);
    for (std::size_t k = 0; k < margins; ++k) limits[k] = floor_of(k).limit();
    // Voxels at or above this are above every margin (a step to spare for rounding): skipped
    // before the division below, which still decides the rest exactly.
    const double above = double(lo) + half + double(margins + 1) * unit;
    for (std::size_t z = inner[2][0]; z < inner[2][1]; ++z)
        for (std::size_t y = inner[1][0]; y < inner[1][1]; ++y)
            for (std::size_t x = inner[0][0]; x < inner[0][1]; ++x) {
                const float d = decoded(x, y, z);
                if (double(d) >= above) continue;
                const double steps = (double(d) - lo - half) / unit;
                if (!(steps < double(margins))) continue;  // above every margin, or NaN: never snapped
                std::size_t k = steps < 0 ? 0 : std::size_t(steps) + 1;
                // The bucket by the float limits, exactly as a decoder compares.
                while (k > 0 && d < limits[k - 1]) --k;
                while (k < margins && !(d < limits[k])) ++k;
                if (k >= margins) continue;
                const double o = original(x, y, z), kept = o - as_sample(d, type), snapped = o - lo;
                gain[k] += snapped * snapped - kept * kept;
            }
    double sum = 0, best = 0;
    std::size_t chosen = margins;
    for (std::size_t k = 0; k < margins; ++k) {
        sum += gain[k];
        if (sum < best) best = sum, chosen = k;
    }
    if (chosen == margins) return {};
    return floor_of(chosen);
}

}  // namespace tamr
