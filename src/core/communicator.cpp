#include "tamr/core/communicator.hpp"

#include <algorithm>
#include <condition_variable>
#include <cstring>
#include <exception>
#include <mutex>
#include <thread>

#include "tamr/core/error.hpp"

namespace tamr {

void SerialCommunicator::exchange(const std::vector<std::span<const unsigned char>>& send,
                                  const std::vector<std::span<unsigned char>>& receive) {
    if (send.size() != 1 || receive.size() != 1 || send[0].size() != receive[0].size())
        throw Error("exchange: one rank sends itself " + std::to_string(send.empty() ? 0 : send[0].size()) + " bytes");
    if (!send[0].empty()) std::memcpy(receive[0].data(), send[0].data(), send[0].size());
}

void sum_in_rank_order(Communicator& comm, std::span<double> values) {
    const int ranks = comm.size(), me = comm.rank();
    if (ranks == 1) return;
    const auto n = values.size(), group = static_cast<std::size_t>(ranks);
    const auto piece = [&](int q) {
        return std::pair{n * std::size_t(q) / group, n * std::size_t(q + 1) / group};
    };
    const auto bytes = [](std::span<double> v) {
        return std::span<unsigned char>(reinterpret_cast<unsigned char*>(v.data()), v.size_bytes());
    };
    const auto [mine0, mine1] = piece(me);
    // Reduce-scatter: rank q gets every rank's piece q and sums them in rank order.
    std::vector<std::vector<double>> incoming(group);
    std::vector<std::span<const unsigned char>> send(group);
    std::vector<std::span<unsigned char>> receive(group);
    for (int q = 0; q < ranks; ++q) {
        if (q == me) continue;
        const auto [b, e] = piece(q);
        send[std::size_t(q)] = bytes(values.subspan(b, e - b));
        incoming[std::size_t(q)].resize(mine1 - mine0);
        receive[std::size_t(q)] = bytes(incoming[std::size_t(q)]);
    }
    comm.exchange(send, receive);
    std::vector<double> total(mine1 - mine0);
    for (int p = 0; p < ranks; ++p) {
        const double* from = p == me ? values.data() + mine0 : incoming[std::size_t(p)].data();
        for (std::size_t i = 0; i < total.size(); ++i) total[i] = p == 0 ? from[i] : total[i] + from[i];
    }
    // All-gather: every rank sends its summed piece to all.
    std::copy(total.begin(), total.end(), values.begin() + std::ptrdiff_t(mine0));
    for (int q = 0; q < ranks; ++q) {
        if (q == me) continue;
        const auto [b, e] = piece(q);
        send[std::size_t(q)] = bytes(values.subspan(mine0, mine1 - mine0));
        receive[std::size_t(q)] = bytes(values.subspan(b, e - b));
    }
    comm.exchange(send, receive);
}

void broadcast_values(Communicator& comm, std::span<double> values, int root) {
    if (comm.size() == 1) return;
    std::vector<unsigned char> bytes;
    if (comm.rank() == root) bytes.assign(reinterpret_cast<const unsigned char*>(values.data()),
                                          reinterpret_cast<const unsigned char*>(values.data()) + values.size_bytes());
    comm.broadcast(bytes, root);
    if (bytes.size() != values.size_bytes())
        throw Error("broadcast: rank " + std::to_string(root) + " sent " + std::to_string(bytes.size()) + " bytes, " +
                    std::to_string(values.size_bytes()) + " expected");
    std::memcpy(values.data(), bytes.data(), bytes.size());
}

namespace {

// What a rank throws when another has failed: the failure itself is reported, not this.
class PeerFailed : public Error {
public:
    using Error::Error;
};

// The state the threads of one local group share: a cyclic barrier that fails when a rank has.
class LocalGroup {
public:
    explicit LocalGroup(int ranks) : ranks_(ranks), slots_(std::size_t(ranks), nullptr) {}
    int size() const { return ranks_; }

    // Deposits `contribution`, waits for every rank, returns everyone's (valid until release()).
    const std::vector<const void*>& arrive(int rank, const void* contribution) {
        slots_[std::size_t(rank)] = contribution;
        wait();
        return slots_;
    }
    // The second half of a collective: nobody reuses the slots before all have read them.
    void release() { wait(); }

    void fail(int rank) {
        std::lock_guard lock(mutex_);
        if (failed_ < 0) failed_ = rank;
        changed_.notify_all();
    }

private:
    void wait() {
        std::unique_lock lock(mutex_);
        if (failed_ >= 0) throw PeerFailed("rank " + std::to_string(failed_) + " failed");
        const std::uint64_t generation = generation_;
        if (++arrived_ == ranks_) {
            arrived_ = 0;
            ++generation_;
            changed_.notify_all();
            return;
        }
        changed_.wait(lock, [&] { return generation_ != generation || failed_ >= 0; });
        if (generation_ == generation) throw PeerFailed("rank " + std::to_string(failed_) + " failed");
    }

    const int ranks_;
    std::vector<const void*> slots_;
    std::mutex mutex_;
    std::condition_variable changed_;
    int arrived_ = 0;
    std::uint64_t generation_ = 0;
    int failed_ = -1;
};

class LocalCommunicator final : public Communicator {
public:
    LocalCommunicator(LocalGroup& group, int rank) : group_(group), rank_(rank) {}
    int rank() const override { return rank_; }
    int size() const override { return group_.size(); }
    void barrier() override {
        group_.arrive(rank_, nullptr);
        group_.release();
    }
    void sum(std::span<std::uint64_t> v) override {
        reduce(v, [](std::uint64_t a, std::uint64_t b) { return a + b; });
    }
    void sum(std::span<double> v) override {
        reduce(v, [](double a, double b) { return a + b; });
    }
    void min(std::span<double> v) override {
        reduce(v, [](double a, double b) { return std::min(a, b); });
    }
    void max(std::span<double> v) override {
        reduce(v, [](double a, double b) { return std::max(a, b); });
    }
    void broadcast(std::vector<unsigned char>& bytes, int root) override {
        const auto& slots = group_.arrive(rank_, &bytes);
        std::vector<unsigned char> copy;
        if (rank_ != root) copy = *static_cast<const std::vector<unsigned char>*>(slots[std::size_t(root)]);
        group_.release();
        if (rank_ != root) bytes = std::move(copy);
    }
    std::vector<std::vector<unsigned char>> gather(std::span<const unsigned char> bytes, int root) override {
        const auto& slots = group_.arrive(rank_, &bytes);
        std::vector<std::vector<unsigned char>> out;
        if (rank_ == root)
            for (const void* s : slots) {
                const auto& b = *static_cast<const std::span<const unsigned char>*>(s);
                out.emplace_back(b.begin(), b.end());
            }
        group_.release();
        return out;
    }
    void exchange(const std::vector<std::span<const unsigned char>>& send,
                  const std::vector<std::span<unsigned char>>& receive) override {
        const auto& slots = group_.arrive(rank_, &send);
        std::string error;
        for (int p = 0; p < size() && error.empty(); ++p) {
            const auto& theirs = *static_cast<const std::vector<std::span<const unsigned char>>*>(slots[std::size_t(p)]);
            const auto& from = theirs[std::size_t(rank_)];
            const auto& to = receive[std::size_t(p)];
            if (from.size() != to.size())
                error = "exchange: rank " + std::to_string(p) + " sends " + std::to_string(from.size()) + " bytes to rank " +
                        std::to_string(rank_) + ", which expects " + std::to_string(to.size());
            else if (!from.empty())
                std::memcpy(to.data(), from.data(), from.size());
        }
        group_.release();
        if (!error.empty()) throw Error(error);
    }

private:
    template <class T, class Op>
    void reduce(std::span<T> v, Op op) {
        const auto& slots = group_.arrive(rank_, &v);
        std::vector<T> out(v.size());
        std::string error;
        for (int p = 0; p < size(); ++p) {
            const auto& theirs = *static_cast<const std::span<T>*>(slots[std::size_t(p)]);
            if (theirs.size() != v.size()) {
                error = "reduction: ranks give " + std::to_string(theirs.size()) + " and " + std::to_string(v.size()) + " values";
                break;
            }
            for (std::size_t i = 0; i < v.size(); ++i) out[i] = p == 0 ? theirs[i] : op(out[i], theirs[i]);
        }
        group_.release();
        if (!error.empty()) throw Error(error);
        std::copy(out.begin(), out.end(), v.begin());
    }

    LocalGroup& group_;
    const int rank_;
};

}  // namespace

void run_local_group(int ranks, const std::function<void(Communicator&)>& body) {
    if (ranks < 1 || ranks > 256) throw InvalidArgument("local group of " + std::to_string(ranks) + " ranks outside [1, 256]");
    LocalGroup group(ranks);
    std::vector<std::exception_ptr> errors(static_cast<std::size_t>(ranks));
    std::vector<std::thread> threads;
    for (int r = 0; r < ranks; ++r)
        threads.emplace_back([&, r] {
            LocalCommunicator comm(group, r);
            try {
                body(comm);
            } catch (...) {
                errors[std::size_t(r)] = std::current_exception();
                group.fail(r);
            }
        });
    for (auto& t : threads) t.join();
    // The rank that failed, not one that only saw it fail.
    std::exception_ptr seen;
    for (const auto& e : errors) {
        if (!e) continue;
        try {
            std::rethrow_exception(e);
        } catch (const PeerFailed&) {
            seen = e;
        }
    }
    if (seen) std::rethrow_exception(seen);
}

}  // namespace tamr
