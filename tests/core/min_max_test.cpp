#include "tamr/core/min_max.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

namespace tamr {
namespace {

// What std::minmax_element finds, for random finite values of every length up to 40 (the loop's
// start, middle and end), ties, one value, and values at the float range's ends.
TEST(MinMax, FindsWhatMinmaxElementFindsForFiniteValues) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> value(-1e6f, 1e6f);
    for (std::size_t n = 1; n <= 40; ++n)
        for (int round = 0; round < 20; ++round) {
            std::vector<float> v(n);
            for (float& x : v) x = round % 3 == 0 ? std::round(value(rng) / 2e5f) : value(rng);
            const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
            EXPECT_EQ(min_max(v), std::make_pair(*lo, *hi)) << n;
        }
    const std::vector<float> ends = {3.f, -std::numeric_limits<float>::max(), std::numeric_limits<float>::max(), -0.f};
    EXPECT_EQ(min_max(ends), std::make_pair(-std::numeric_limits<float>::max(), std::numeric_limits<float>::max()));
    EXPECT_EQ(min_max(std::vector<float>{5.f}), std::make_pair(5.f, 5.f));
    EXPECT_EQ(min_max(std::vector<float>(9, -2.f)), std::make_pair(-2.f, -2.f));
    EXPECT_EQ(min_max({}), std::make_pair(INFINITY, -INFINITY));
}

}  // namespace
}  // namespace tamr
