#pragma once
// Comparisons of volumes read back against what was written.

#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "tamr/volume/volume_info.hpp"

namespace tamr::test {

/// The box of `volume` (X x Y x Z, x fastest), x fastest.
inline std::vector<float> crop(const std::vector<float>& volume, const Dims3& dims, const Box& box) {
    std::vector<float> out;
    for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
        for (std::size_t y = box.begin[1]; y < box.end[1]; ++y)
            for (std::size_t x = box.begin[0]; x < box.end[0]; ++x) out.push_back(volume[x + dims[0] * (y + dims[1] * z)]);
    return out;
}

/// Bit patterns, so that -0 and 0 differ and NaN would not hide.
inline void expect_bits_equal(std::span<const float> got, std::span<const float> want, const std::string& what) {
    ASSERT_EQ(got.size(), want.size()) << what;
    for (std::size_t i = 0; i < want.size(); ++i)
        ASSERT_EQ(std::bit_cast<std::uint32_t>(got[i]), std::bit_cast<std::uint32_t>(want[i]))
            << what << " sample " << i << ": " << got[i] << " instead of " << want[i];
}

}  // namespace tamr::test
