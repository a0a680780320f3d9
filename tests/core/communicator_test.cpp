// The collectives of a local group (ranks as threads): what every distributed build relies on.
// Also run under ThreadSanitizer (make test-tsan).
#include "tamr/core/communicator.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <numeric>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

// Rank r's value of element i in SumInRankOrderAddsInRankOrderOnEveryRank: in rank order the
// last 1 survives, in reverse order or as a tree ((v0 + v1) + (v2 + v3), as an MPI reduction may
// add) both ones are lost.
double order_sensitive(int r, std::size_t i) {
    const double base[4] = {1e16, 1.0, -1e16, 1.0};
    return base[r] * double(1 + i % 7);
}

TEST(LocalGroup, ReductionsBroadcastAndGatherGiveEveryRankTheSameAnswer) {
    constexpr int kRanks = 4;
    std::atomic<int> checked{0};
    run_local_group(kRanks, [&](Communicator& comm) {
        ASSERT_EQ(comm.size(), kRanks);
        const int r = comm.rank();
        std::vector<std::uint64_t> counts{std::uint64_t(r), 1};
        comm.sum(counts);
        EXPECT_EQ(counts, (std::vector<std::uint64_t>{0 + 1 + 2 + 3, kRanks}));
        // One contributor per element: the sum is that element, exactly.
        std::vector<double> rows(kRanks, 0.0);
        rows[std::size_t(r)] = 0.1 * (r + 1);
        comm.sum(rows);
        for (int q = 0; q < kRanks; ++q) EXPECT_EQ(rows[std::size_t(q)], 0.1 * (q + 1));
        double lo[2] = {double(r), -double(r)};
        comm.min(lo);
        EXPECT_EQ(lo[0], 0);
        EXPECT_EQ(lo[1], -3);
        double hi[1] = {double(10 - r)};
        comm.max(hi);
        EXPECT_EQ(hi[0], 10);
        std::vector<unsigned char> bytes;
        if (r == 2) bytes = {7, 8, 9};
        comm.broadcast(bytes, 2);
        EXPECT_EQ(bytes, (std::vector<unsigned char>{7, 8, 9}));
        const std::vector<unsigned char> mine(std::size_t(r), static_cast<unsigned char>(r));
        const auto all = comm.gather(mine, 1);
        if (r == 1) {
            ASSERT_EQ(all.size(), std::size_t(kRanks));
            for (int q = 0; q < kRanks; ++q) EXPECT_EQ(all[std::size_t(q)], std::vector<unsigned char>(std::size_t(q), static_cast<unsigned char>(q)));
        } else {
            EXPECT_TRUE(all.empty());
        }
        comm.barrier();
        ++checked;
    });
    EXPECT_EQ(checked.load(), kRanks);
}

TEST(LocalGroup, ExchangeDeliversEachPairsBytes) {
    constexpr int kRanks = 3;
    run_local_group(kRanks, [&](Communicator& comm) {
        const int r = comm.rank();
        // Rank r sends q a block of (r + q) bytes of value 10 r + q.
        std::vector<std::vector<unsigned char>> out(kRanks), in(kRanks);
        std::vector<std::span<const unsigned char>> send(kRanks);
        std::vector<std::span<unsigned char>> receive(kRanks);
        for (int q = 0; q < kRanks; ++q) {
            out[std::size_t(q)].assign(std::size_t(r + q), static_cast<unsigned char>(10 * r + q));
            in[std::size_t(q)].resize(std::size_t(q + r));
            send[std::size_t(q)] = out[std::size_t(q)];
            receive[std::size_t(q)] = in[std::size_t(q)];
        }
        comm.exchange(send, receive);
        for (int p = 0; p < kRanks; ++p)
            EXPECT_EQ(in[std::size_t(p)], std::vector<unsigned char>(std::size_t(p + r), static_cast<unsigned char>(10 * p + r)));
    });
}

// Values whose sum depends on the order of the additions: rank order must give ((v0 + v1) + v2)
// + v3 on every rank, bit for bit, for lengths that do not split evenly (and shorter than N).
TEST(LocalGroup, SumInRankOrderAddsInRankOrderOnEveryRank) {
    constexpr int kRanks = 4;
    for (const std::size_t length : {std::size_t(0), std::size_t(3), std::size_t(10), std::size_t(1001)}) {
        const auto value = order_sensitive;
        std::vector<double> expected(length);
        for (std::size_t i = 0; i < length; ++i) {
            double total = value(0, i);
            for (int r = 1; r < kRanks; ++r) total += value(r, i);
            expected[i] = total;
        }
        run_local_group(kRanks, [&](Communicator& comm) {
            std::vector<double> mine(length);
            for (std::size_t i = 0; i < length; ++i) mine[i] = value(comm.rank(), i);
            sum_in_rank_order(comm, mine);
            for (std::size_t i = 0; i < length; ++i) ASSERT_EQ(mine[i], expected[i]) << "element " << i << " of " << length;
        });
    }
    // Another order gives other bits for these values: the test can tell orders apart.
    for (std::size_t i = 0; i < 7; ++i) {
        const double reversed = ((order_sensitive(3, i) + order_sensitive(2, i)) + order_sensitive(1, i)) + order_sensitive(0, i);
        const double ordered = ((order_sensitive(0, i) + order_sensitive(1, i)) + order_sensitive(2, i)) + order_sensitive(3, i);
        const double tree = (order_sensitive(0, i) + order_sensitive(1, i)) + (order_sensitive(2, i) + order_sensitive(3, i));
        EXPECT_NE(reversed, ordered) << i;
        EXPECT_NE(tree, ordered) << i;
    }
}

TEST(LocalGroup, BroadcastValuesCopiesTheRootsDoubles) {
    run_local_group(3, [&](Communicator& comm) {
        std::vector<double> v(5, double(comm.rank()));
        broadcast_values(comm, v, 1);
        EXPECT_EQ(v, std::vector<double>(5, 1.0));
        // A root that sends another count than a rank expects: that rank throws.
        std::vector<double> other(comm.rank() == 1 ? 3 : 2);
        if (comm.rank() == 1)
            broadcast_values(comm, other, 1);
        else
            EXPECT_THROW(broadcast_values(comm, other, 1), Error);
    });
}

TEST(LocalGroup, ASizeMismatchIsAnErrorNotACorruption) {
    EXPECT_THROW(run_local_group(2,
                                 [&](Communicator& comm) {
                                     std::vector<unsigned char> a(4), b(comm.rank() == 0 ? 3 : 4);
                                     std::vector<std::span<const unsigned char>> send{a, a};
                                     std::vector<std::span<unsigned char>> receive{b, b};
                                     comm.exchange(send, receive);
                                 }),
                 Error);
}

TEST(LocalGroup, TheFailingRanksErrorReachesTheCallerAndNoRankHangs) {
    std::atomic<int> saw_failure{0};
    try {
        run_local_group(3, [&](Communicator& comm) {
            if (comm.rank() == 1) throw IoError("disk full on rank 1");
            try {
                comm.barrier();  // rank 1 never arrives
            } catch (const Error&) {
                ++saw_failure;
                throw;
            }
        });
        FAIL() << "no error";
    } catch (const IoError& e) {
        EXPECT_STREQ(e.what(), "disk full on rank 1");
    }
    EXPECT_EQ(saw_failure.load(), 2);
}

TEST(SerialCommunicator, IsAGroupOfOne) {
    SerialCommunicator one;
    EXPECT_EQ(one.size(), 1);
    std::vector<unsigned char> a{1, 2}, b(2);
    one.exchange({std::span<const unsigned char>(a)}, {std::span<unsigned char>(b)});
    EXPECT_EQ(a, b);
    EXPECT_EQ(one.gather(a, 0), (std::vector<std::vector<unsigned char>>{a}));
    EXPECT_THROW(run_local_group(0, [](Communicator&) {}), InvalidArgument);
}

}  // namespace
}  // namespace tamr
