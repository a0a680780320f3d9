#pragma once
// The smallest and the largest of many floats, as the builders ask it of every brick.

#include <cstddef>
#include <span>
#include <utility>

namespace tamr {

/// The smallest and the largest of `values` (+inf and -inf when empty): for finite values those
/// std::minmax_element finds. Out of line on purpose: inlined into a large function, GCC kept
/// the running values in memory (a float live across a call there), three to five times slower.
std::pair<float, float> min_max(std::span<const float> values);

}  // namespace tamr
