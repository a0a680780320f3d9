#pragma once
// The collectives a distributed build needs (issue 18, docs/cluster.md), behind an interface so
// the builders do not depend on MPI: the MPI implementation lives in module `mpi`
// (TAMR_WITH_MPI); SerialCommunicator is a group of one; run_local_group runs N ranks as threads
// of one process (tests, and the same code paths without MPI).
//
// Every call is collective: each rank of the group makes the same calls in the same order.
// Results never depend on timing: sums are exact for the integers and for vectors where each
// element has one contributing rank (the others give 0), which is how the builders use them.

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

namespace tamr {

class Communicator {
public:
    virtual ~Communicator() = default;
    virtual int rank() const = 0;
    virtual int size() const = 0;
    virtual void barrier() = 0;
    /// Element-wise over the ranks, the result on every rank.
    virtual void sum(std::span<std::uint64_t> values) = 0;
    virtual void sum(std::span<double> values) = 0;
    virtual void min(std::span<double> values) = 0;
    virtual void max(std::span<double> values) = 0;
    /// Root's bytes on every rank (others' `bytes` are replaced).
    virtual void broadcast(std::vector<unsigned char>& bytes, int root) = 0;
    /// Every rank's bytes on `root`, in rank order (empty elsewhere).
    virtual std::vector<std::vector<unsigned char>> gather(std::span<const unsigned char> bytes, int root) = 0;
    /// Point to point, all at once: send[q] goes to rank q, receive[p] gets what rank p sends
    /// this one. Both sides know the sizes (receive[p] is sized to what p sends; a mismatch
    /// throws Error); any size, chunked below the 2 GiB of one MPI message.
    virtual void exchange(const std::vector<std::span<const unsigned char>>& send,
                          const std::vector<std::span<unsigned char>>& receive) = 0;
};

/// Element-wise sum over the ranks in rank order, ((v_0 + v_1) + v_2) + ..., the same bits on
/// every rank whatever the timing or the MPI library's reduction tree (a reduce-scatter and an
/// all-gather over exchange(): each rank sums 1/N of the elements). What model 2's global HOOI
/// sums with (issue 18: "in a fixed order").
void sum_in_rank_order(Communicator& comm, std::span<double> values);

/// Root's doubles on every rank (through broadcast()).
void broadcast_values(Communicator& comm, std::span<double> values, int root);

/// The group of one process: collectives are copies.
class SerialCommunicator final : public Communicator {
public:
    int rank() const override { return 0; }
    int size() const override { return 1; }
    void barrier() override {}
    void sum(std::span<std::uint64_t>) override {}
    void sum(std::span<double>) override {}
    void min(std::span<double>) override {}
    void max(std::span<double>) override {}
    void broadcast(std::vector<unsigned char>&, int) override {}
    std::vector<std::vector<unsigned char>> gather(std::span<const unsigned char> bytes, int) override {
        return {std::vector<unsigned char>(bytes.begin(), bytes.end())};
    }
    void exchange(const std::vector<std::span<const unsigned char>>& send,
                  const std::vector<std::span<unsigned char>>& receive) override;
};

/// Runs body on `ranks` threads, one rank each, with collectives between them. A rank that
/// throws fails the group: the others throw Error("rank N failed") from their next collective,
/// and the first rank's exception is rethrown here after every thread has ended.
void run_local_group(int ranks, const std::function<void(Communicator&)>& body);

}  // namespace tamr
