#pragma once
// 8-bit CT-like volumes for the error-bounded mode's tests: a body of blobs `v` with Gaussian
// noise of `sigma` units over exact air (0), rounded and clamped to 0..255.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "support/temp_dir.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr::test {

inline std::vector<std::uint8_t> noisy_body(const Tensor<float>& v, std::mt19937& rng, float sigma = 4) {
    std::normal_distribution<float> noise(0.f, sigma);
    std::vector<std::uint8_t> samples(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i)
        samples[i] = v.data()[i] < 0.35f ? 0 : std::uint8_t(std::clamp(std::lround(40 + 150 * v.data()[i] + noise(rng)), 0L, 255L));
    return samples;
}

/// blobs_volume(dims, 5) made a noisy body (noise of 3 units, seed 7), written as `name` (raw u8)
/// in `dir`; returns what opens it (open_volume of the path with these options).
inline OpenOptions write_noisy_ct_raw(const TempDir& dir, const Dims3& dims, const std::string& name = "v.raw") {
    std::mt19937 rng(7);
    const std::vector<std::uint8_t> samples = noisy_body(blobs_volume(Shape{dims[0], dims[1], dims[2]}, 5), rng, 3);
    Tensor<float> v(Shape{dims[0], dims[1], dims[2]});
    std::copy(samples.begin(), samples.end(), v.data());
    write_raw(dir / name, v.view(), DType::u8);
    OpenOptions open;
    open.dims = dims;
    open.dtype = DType::u8;
    return open;
}

}  // namespace tamr::test
