#pragma once
// An 8-bit CT-like volume for the error-bounded mode's tests: a body of blobs with Gaussian noise
// of `sigma` units over exact air (0), rounded and clamped to 0..255, held as floats.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr::test {

inline Tensor<float> noisy_ct_body(const Shape& dims, std::uint64_t seed = 7, float sigma = 3) {
    Tensor<float> v = blobs_volume(dims, 5);
    std::mt19937 rng(static_cast<std::mt19937::result_type>(seed));
    std::normal_distribution<float> noise(0.f, sigma);
    for (float& x : v.values()) x = x < 0.35f ? 0.f : std::clamp(std::round(40 + 150 * x + noise(rng)), 0.f, 255.f);
    return v;
}

}  // namespace tamr::test
