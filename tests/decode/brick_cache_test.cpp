#include "tamr/decode/brick_cache.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

namespace tamr {
namespace {

Tensor<float> brick_of(float value) {
    Tensor<float> t(Shape{4, 4, 4});  // 256 bytes
    t.fill(value);
    return t;
}

TEST(DecodedBrickCache, HitsMissesAndLeastRecentlyUsedEvictionUnderTheBudget) {
    DecodedBrickCache cache(3 * 256);
    int decodes = 0;
    auto get = [&](std::uint64_t node) {
        return cache.get({node, 8}, [&] {
            ++decodes;
            return brick_of(float(node));
        });
    };
    EXPECT_EQ((*get(1))(0, 0, 0), 1.f);
    get(2);
    get(3);
    EXPECT_EQ(decodes, 3);
    get(1);  // a hit; 2 is now the least recently used
    EXPECT_EQ(decodes, 3);
    get(4);  // evicts 2
    auto c = cache.counters();
    EXPECT_EQ(c.hits, 1u);
    EXPECT_EQ(c.misses, 4u);
    EXPECT_EQ(c.evictions, 1u);
    EXPECT_EQ(c.entries, 3u);
    EXPECT_LE(c.bytes, cache.budget());
    get(1);
    get(3);
    EXPECT_EQ(decodes, 4);
    get(2);  // decoded again
    EXPECT_EQ(decodes, 5);
    // Another rank is another entry.
    cache.get({1, 4}, [&] { ++decodes; return brick_of(-1.f); });
    EXPECT_EQ(decodes, 6);
}

TEST(DecodedBrickCache, BricksAboveTheBudgetAreReturnedButNotKept) {
    DecodedBrickCache cache(100);
    const auto b = cache.get({7, 1}, [] { return brick_of(7.f); });
    EXPECT_EQ((*b)(3, 3, 3), 7.f);
    EXPECT_EQ(cache.counters().entries, 0u);
}

TEST(DecodedBrickCache, ManyThreadsSeeConsistentBricks) {
    DecodedBrickCache cache(20 * 256);
    std::atomic<int> wrong{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t)
        threads.emplace_back([&, t] {
            for (int i = 0; i < 2000; ++i) {
                const std::uint64_t node = std::uint64_t((i * 7 + t) % 40);
                const auto b = cache.get({node, 2}, [&] { return brick_of(float(node)); });
                if ((*b)(1, 2, 3) != float(node)) ++wrong;
            }
        });
    for (auto& th : threads) th.join();
    EXPECT_EQ(wrong.load(), 0);
    const auto c = cache.counters();
    EXPECT_EQ(c.hits + c.misses, 8000u);
    EXPECT_LE(c.bytes, cache.budget());
}

}  // namespace
}  // namespace tamr
