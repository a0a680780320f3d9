#pragma once
// Deterministic generated volumes (no disk needed): tests, the demo, benchmarks.

#include <cstdint>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

/// The Marschner-Lobb test signal (Marschner & Lobb 1994) sampled on [-1, 1]^3, values in
/// [0, 1]; alpha = 0.25, f_M = 6 as in the original paper. dims must be order 3.
Tensor<float> marschner_lobb(const Shape& dims);

/// Smooth multiscale structure for demos and benchmarks: seeded Gaussian blobs of several
/// sizes, a spherical shell and mild noise, values roughly in [0, 1]. dims must be order 3.
Tensor<float> blobs_volume(const Shape& dims, std::uint64_t seed = 7);

}  // namespace tamr
