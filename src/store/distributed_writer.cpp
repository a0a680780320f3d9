#include "tamr/store/distributed_writer.hpp"

#include <fcntl.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <tuple>

#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"

namespace tamr {

namespace {

// Runs `step` on `root` only and makes its outcome everyone's: the others throw what it threw
// (as an IoError with its message), or get the bytes it returned.
std::vector<unsigned char> on_root(Communicator& comm, int root, const std::function<std::vector<unsigned char>()>& step) {
    std::vector<unsigned char> status;
    std::exception_ptr error;
    if (comm.rank() == root) {
        try {
            status = step();
            status.insert(status.begin(), 1);
        } catch (const std::exception& e) {
            error = std::current_exception();
            const std::string what = e.what();
            status.assign(1, 0);
            status.insert(status.end(), what.begin(), what.end());
        }
    }
    comm.broadcast(status, root);
    if (error) std::rethrow_exception(error);
    if (status.empty() || status[0] != 1) throw IoError(std::string(status.begin() + (status.empty() ? 0 : 1), status.end()));
    status.erase(status.begin());
    return status;
}

}  // namespace

DistributedContainerWriter::DistributedContainerWriter(std::filesystem::path path, ContainerHeader header, Communicator& comm,
                                                       std::vector<RowId> row_order)
    : path_(std::move(path)), header_(std::move(header)), comm_(comm), row_order_(std::move(row_order)) {
    const auto name = on_root(comm_, 0, [&] {
        writer_ = std::make_unique<ContainerWriter>(path_, header_);
        const std::string t = writer_->temporary_path().string();
        return std::vector<unsigned char>(t.begin(), t.end());
    });
    temporary_ = std::string(name.begin(), name.end());
    // This rank's payloads until finish(), on the output's file system, unlinked at once.
    std::filesystem::path spool_name;
    const int created = create_temporary_file(path_, spool_name);  // write only: reopened to read back
    spool_ = ::open(spool_name.c_str(), O_RDWR | O_CLOEXEC);
    const int error = errno;
    ::close(created);
    ::unlink(spool_name.c_str());
    if (spool_ < 0) throw IoError("cannot open " + spool_name.string() + ": " + std::strerror(error));
}

DistributedContainerWriter::~DistributedContainerWriter() {
    if (spool_ >= 0) ::close(spool_);
}

void DistributedContainerWriter::add_brick(const BrickId& brick, std::span<const unsigned char> payload, std::uint32_t rank,
                                           const std::array<float, kMaxLodRanks>& lod_errors, const BrickFloor& floor) {
    BrickEntry e;
    e.brick = brick;
    e.rank = rank;
    e.floor = floor;
    e.size = payload.size();
    e.checksum = XXH3_64bits(payload.data(), payload.size());
    e.lod_errors = lod_errors;
    {
        std::lock_guard lock(mutex_);
        e.offset = spooled_;
        spooled_ += payload.size();
        entries_.push_back(e);
    }
    write_fully_at(spool_, payload.data(), payload.size(), e.offset, "a temporary file next to " + path_.string());
}

void DistributedContainerWriter::add_constant_brick(const BrickId& brick, float value,
                                                    const std::array<float, kMaxLodRanks>& lod_errors) {
    BrickEntry e;
    e.brick = brick;
    e.flags = BrickEntry::kConstant;
    e.constant = value;
    e.lod_errors = lod_errors;
    std::lock_guard lock(mutex_);
    entries_.push_back(e);
}

void DistributedContainerWriter::set_bases(std::span<const unsigned char> bases) {
    if (writer_) writer_->set_bases(bases);  // rank 0 writes them; every rank has the same bytes
}

std::uint64_t DistributedContainerWriter::finish() {
    std::lock_guard lock(mutex_);
    // Row ordinals in payload order.
    const Octree octree = header_.octree();
    std::vector<std::size_t> level_base(octree.level_count() + 1, 0);
    for (std::size_t l = 0; l < octree.level_count(); ++l) level_base[l + 1] = level_base[l] + octree.grid(l)[2];
    std::vector<std::size_t> ordinal(level_base.back(), 0);
    if (row_order_.size() != ordinal.size()) throw InvalidArgument("distributed writer: the row order does not list every row once");
    for (std::size_t k = 0; k < row_order_.size(); ++k) ordinal[level_base[row_order_[k].level] + row_order_[k].row] = k;
    const auto row_of = [&](const BrickEntry& e) { return ordinal[level_base[e.brick.level] + e.brick.position[2]]; };

    // Bytes per row, summed over ranks (each row has one owner: the sum is exact).
    std::vector<std::uint64_t> bytes(2 * ordinal.size(), 0);
    for (const BrickEntry& e : entries_) {
        bytes[row_of(e)] += e.size;
        bytes[ordinal.size() + row_of(e)] = 1;
    }
    comm_.sum(bytes);
    std::vector<std::uint64_t> start(ordinal.size() + 1, 0);
    for (std::size_t k = 0; k < ordinal.size(); ++k) {
        if (bytes[ordinal.size() + k] > 1)
            throw InvalidArgument("distributed writer: row " + std::to_string(k) + " has bricks from " +
                                  std::to_string(bytes[ordinal.size() + k]) + " ranks");
        start[k + 1] = start[k] + bytes[k];
    }

    // This rank's payloads at their places: rows in order, a row's bricks by (y, x).
    std::sort(entries_.begin(), entries_.end(), [&](const BrickEntry& a, const BrickEntry& b) {
        return std::tuple(row_of(a), a.brick.position[1], a.brick.position[0]) <
               std::tuple(row_of(b), b.brick.position[1], b.brick.position[0]);
    });
    const int out = ::open(temporary_.c_str(), O_WRONLY | O_CLOEXEC);
    if (out < 0) throw IoError("cannot open " + temporary_.string() + " (rank 0's container): " + std::strerror(errno));
    try {
        std::vector<std::uint64_t> cursor(start.begin(), start.end() - 1);
        std::vector<unsigned char> buffer;
        for (BrickEntry& e : entries_) {
            if (e.is_constant()) continue;
            const std::uint64_t place = std::uint64_t(kContainerHeaderBytes) + cursor[row_of(e)];
            cursor[row_of(e)] += e.size;
            buffer.resize(e.size);
            read_fully_at(spool_, buffer.data(), buffer.size(), e.offset, "this rank's payloads");
            write_fully_at(out, buffer.data(), buffer.size(), place, temporary_.string());
            e.offset = place;
        }
        if (::fsync(out) != 0) throw IoError("cannot flush " + temporary_.string() + ": " + std::strerror(errno));
    } catch (...) {
        ::close(out);
        throw;
    }
    ::close(out);

    // The index on rank 0: every rank has written its payloads when it gets there.
    static_assert(std::is_trivially_copyable_v<BrickEntry>);
    const auto gathered = comm_.gather(
        {reinterpret_cast<const unsigned char*>(entries_.data()), entries_.size() * sizeof(BrickEntry)}, 0);
    const auto size = on_root(comm_, 0, [&] {
        writer_->place_payloads(start.back());
        for (const auto& part : gathered) {
            if (part.size() % sizeof(BrickEntry)) throw FormatError("distributed writer: a rank sent a partial index entry");
            for (std::size_t i = 0; i < part.size(); i += sizeof(BrickEntry)) {
                BrickEntry e;
                std::memcpy(&e, part.data() + i, sizeof e);
                writer_->add_placed_brick(e);
            }
        }
        writer_->set_range(range_);
        writer_->finish();
        const std::uint64_t file_size = std::filesystem::file_size(path_);
        std::vector<unsigned char> b(sizeof file_size);
        std::memcpy(b.data(), &file_size, sizeof file_size);
        return b;
    });
    std::uint64_t file_size = 0;
    std::memcpy(&file_size, size.data(), std::min(size.size(), sizeof file_size));
    return file_size;
}

}  // namespace tamr
