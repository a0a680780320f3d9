#include "tamr/core/thread_pool.hpp"

#include <gtest/gtest.h>

#include <thread>

#include <atomic>
#include <stdexcept>
#include <vector>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(ThreadPool, ParallelForVisitsEveryIndexExactlyOnce) {
    ThreadPool pool(4);
    for (std::size_t count : {0u, 1u, 3u, 1000u}) {
        std::vector<std::atomic<int>> visits(count);
        pool.parallel_for(count, [&](std::size_t i) { visits[i]++; });
        for (std::size_t i = 0; i < count; ++i) EXPECT_EQ(visits[i].load(), 1) << "index " << i;
    }
}

TEST(ThreadPool, FirstExceptionIsRethrownAndPoolStaysUsable) {
    ThreadPool pool(3);
    EXPECT_THROW(pool.parallel_for(100, [](std::size_t i) {
        if (i == 42) throw std::runtime_error("boom");
    }), std::runtime_error);
    std::atomic<std::size_t> sum{0};
    pool.parallel_for(10, [&](std::size_t i) { sum += i; });
    EXPECT_EQ(sum.load(), 45u);
}

TEST(ThreadPool, NestedParallelForRunsSequentiallyInsideATask) {
    ThreadPool pool(2);
    std::atomic<int> inner{0};
    pool.parallel_for(4, [&](std::size_t) {
        EXPECT_TRUE(ThreadPool::in_parallel_region());
        pool.parallel_for(5, [&](std::size_t) { inner++; });
    });
    EXPECT_EQ(inner.load(), 20);
    EXPECT_FALSE(ThreadPool::in_parallel_region());
}

}  // namespace
TEST(ThreadPool, LoopsSubmittedFromSeveralThreadsAtOnceEachVisitEveryIndexOnce) {
    // One pool, four outside threads submitting loops concurrently (a renderer and loaders):
    // each loop must see exactly its own indices.
    ThreadPool pool(3);
    std::vector<std::thread> callers;
    std::vector<int> ok(4, 0);
    for (int c = 0; c < 4; ++c)
        callers.emplace_back([&, c] {
            bool good = true;
            for (int round = 0; round < 50; ++round) {
                std::vector<std::atomic<int>> seen(200 + c);
                pool.parallel_for(seen.size(), [&](std::size_t i) { seen[i]++; });
                for (const auto& s : seen) good = good && s.load() == 1;
            }
            ok[c] = good;
        });
    for (auto& t : callers) t.join();
    for (int c = 0; c < 4; ++c) EXPECT_TRUE(ok[c]) << "caller " << c;
}

}  // namespace tamr

namespace tamr {
namespace {

// --threads 100000 once hung in the constructor after thread creation failed.
TEST(ThreadPool, TooManyThreadsAreRefusedBeforeAnyStarts) {
    EXPECT_THROW(ThreadPool(ThreadPool::kMaxThreads + 1), InvalidArgument);
    EXPECT_THROW(ThreadPool(std::size_t(-1)), InvalidArgument);
    ThreadPool pool(3);
    EXPECT_EQ(pool.size(), 3u);
}

}  // namespace
}  // namespace tamr
