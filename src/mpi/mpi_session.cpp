#include "tamr/mpi/mpi_session.hpp"

#include <mpi.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {

void check(int code, const char* what) {
    if (code == MPI_SUCCESS) return;
    char text[MPI_MAX_ERROR_STRING];
    int length = 0;
    MPI_Error_string(code, text, &length);
    throw Error(std::string(what) + " failed: " + std::string(text, std::size_t(std::max(length, 0))));
}

// One MPI message carries at most INT_MAX elements: larger transfers go in chunks of 1 GiB.
constexpr std::size_t kChunk = std::size_t(1) << 30;

class MpiCommunicator final : public Communicator {
public:
    MpiCommunicator() {
        check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
        check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
    }
    int rank() const override { return rank_; }
    int size() const override { return size_; }
    void barrier() override { check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier"); }
    void sum(std::span<std::uint64_t> v) override { reduce(v.data(), v.size(), MPI_UINT64_T, MPI_SUM); }
    void sum(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_SUM); }
    void min(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_MIN); }
    void max(std::span<double> v) override { reduce(v.data(), v.size(), MPI_DOUBLE, MPI_MAX); }

    void broadcast(std::vector<unsigned char>& bytes, int root) override {
        std::uint64_t n = bytes.size();
        check(MPI_Bcast(&n, 1, MPI_UINT64_T, root, MPI_COMM_WORLD), "MPI_Bcast");
        bytes.resize(n);
        for (std::size_t at = 0; at < n; at += kChunk)
            check(MPI_Bcast(bytes.data() + at, int(std::min(kChunk, n - at)), MPI_BYTE, root, MPI_COMM_WORLD), "MPI_Bcast");
    }

    std::vector<std::vector<unsigned char>> gather(std::span<const unsigned char> bytes, int root) override {
        // Sizes first, then one message per rank (point to point: any size).
        std::uint64_t n = bytes.size();
        std::vector<std::uint64_t> sizes(rank_ == root ? std::size_t(size_) : 0);
        check(MPI_Gather(&n, 1, MPI_UINT64_T, sizes.data(), 1, MPI_UINT64_T, root, MPI_COMM_WORLD), "MPI_Gather");
        std::vector<std::vector<unsigned char>> out;
        if (rank_ == root) {
            out.resize(std::size_t(size_));
            for (int p = 0; p < size_; ++p) {
                out[std::size_t(p)].resize(sizes[std::size_t(p)]);
                if (p == root)
                    std::copy(bytes.begin(), bytes.end(), out[std::size_t(p)].begin());
                else
                    receive_all(out[std::size_t(p)].data(), out[std::size_t(p)].size(), p);
            }
        } else {
            send_all(bytes.data(), bytes.size(), root);
        }
        return out;
    }

    void exchange(const std::vector<std::span<const unsigned char>>& send,
                  const std::vector<std::span<unsigned char>>& receive) override {
        if (send.size() != std::size_t(size_) || receive.size() != std::size_t(size_))
            throw Error("exchange: one span per rank is needed");
        std::vector<MPI_Request> requests;
        for (int p = 0; p < size_; ++p) {
            const auto& to = receive[std::size_t(p)];
            if (p == rank_) {
                const auto& mine = send[std::size_t(p)];
                if (mine.size() != to.size()) throw Error("exchange: this rank sends itself a different size");
                std::copy(mine.begin(), mine.end(), to.begin());
                continue;
            }
            for (std::size_t at = 0; at < to.size(); at += kChunk) {
                requests.emplace_back();
                check(MPI_Irecv(to.data() + at, int(std::min(kChunk, to.size() - at)), MPI_BYTE, p, kTag, MPI_COMM_WORLD,
                                &requests.back()),
                      "MPI_Irecv");
            }
        }
        for (int p = 0; p < size_; ++p) {
            const auto& from = send[std::size_t(p)];
            if (p == rank_) continue;
            for (std::size_t at = 0; at < from.size(); at += kChunk) {
                requests.emplace_back();
                check(MPI_Isend(from.data() + at, int(std::min(kChunk, from.size() - at)), MPI_BYTE, p, kTag, MPI_COMM_WORLD,
                                &requests.back()),
                      "MPI_Isend");
            }
        }
        // Sizes are agreed in advance: a message of another size is an error (MPI_ERR_TRUNCATE).
        check(MPI_Waitall(int(requests.size()), requests.data(), MPI_STATUSES_IGNORE), "MPI_Waitall");
    }

private:
    static constexpr int kTag = 18;

    void reduce(void* data, std::size_t n, MPI_Datatype type, MPI_Op op) {
        if (n > std::size_t(1) << 30) throw Error("reduction of more than 2^30 values");
        check(MPI_Allreduce(MPI_IN_PLACE, data, int(n), type, op, MPI_COMM_WORLD), "MPI_Allreduce");
    }
    void send_all(const unsigned char* p, std::size_t n, int to) {
        for (std::size_t at = 0; at < n; at += kChunk)
            check(MPI_Send(p + at, int(std::min(kChunk, n - at)), MPI_BYTE, to, kTag, MPI_COMM_WORLD), "MPI_Send");
    }
    void receive_all(unsigned char* p, std::size_t n, int from) {
        for (std::size_t at = 0; at < n; at += kChunk)
            check(MPI_Recv(p + at, int(std::min(kChunk, n - at)), MPI_BYTE, from, kTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE), "MPI_Recv");
    }

    int rank_ = 0, size_ = 1;
};

}  // namespace

bool MpiSession::launched() {
    for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
        if (std::getenv(name)) return true;
    return false;
}

MpiSession::MpiSession(int* argc, char*** argv) {
    int provided = 0;
    check(MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
    // Errors come back as codes (check() turns them into exceptions), not as an abort.
    MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_RETURN);
    world_ = std::make_unique<MpiCommunicator>();
}

MpiSession::~MpiSession() {
    world_.reset();
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (!finalized) MPI_Finalize();
}

void MpiSession::abort(int code) {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::abort();
}

}  // namespace tamr
