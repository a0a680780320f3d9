#pragma once
// One container from many processes (issue 18, docs/cluster.md): every rank of a distributed
// build hands its own bricks to a DistributedContainerWriter, which spools their payloads to
// an unlinked temporary file of its own. finish() is collective: the ranks sum their bytes per
// row, place every payload where the single-process build puts it (rows in the order the
// caller gives, bricks of a row by position), write them into rank 0's temporary container at
// those offsets, and gather the index on rank 0, which writes index and header, fsyncs and
// renames only after every rank has written. The file equals the single-process one byte for
// byte; nothing appears under the final name unless every rank succeeded.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <vector>

#include "tamr/core/communicator.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/store/container.hpp"

namespace tamr {

class DistributedContainerWriter final : public BrickSink {
public:
    /// Collective. `row_order`: the payload order of rows (bricked_row_order for model 1,
    /// global_row_order for model 2). A
    /// row's bricks must all come from one rank. Throws IoError, InvalidArgument (on every rank:
    /// rank 0's failure to create the file is broadcast).
    DistributedContainerWriter(std::filesystem::path path, ContainerHeader header, Communicator& comm,
                               std::vector<RowId> row_order);
    ~DistributedContainerWriter() override;
    DistributedContainerWriter(const DistributedContainerWriter&) = delete;
    DistributedContainerWriter& operator=(const DistributedContainerWriter&) = delete;

    /// This rank's bricks (thread safe).
    void add_brick(const BrickId& brick, std::span<const unsigned char> payload, std::uint32_t rank,
                   const std::array<float, kMaxLodRanks>& lod_errors = {}, const BrickFloor& floor = {}) override;
    void add_constant_brick(const BrickId& brick, float value, const std::array<float, kMaxLodRanks>& lod_errors = {}) override;
    /// The whole source's range (the builder reduces it over the ranks first).
    void set_range(const ValueRange& range) override { range_ = range; }
    /// Model 2's bases, the same bytes on every rank (rank 0 writes them).
    void set_bases(std::span<const unsigned char> bases) override;

    /// Collective: writes and renames the container. Returns its size in bytes on every rank.
    /// Throws on every rank when any rank fails (a failure on rank 0 is broadcast).
    std::uint64_t finish();

private:
    std::filesystem::path path_;
    ContainerHeader header_;
    Communicator& comm_;
    std::vector<RowId> row_order_;
    std::unique_ptr<ContainerWriter> writer_;  // rank 0
    std::filesystem::path temporary_;          // rank 0's container file, every rank writes into it
    int spool_ = -1;  // unlinked: gone whatever ends this process
    std::uint64_t spooled_ = 0;
    std::mutex mutex_;
    std::vector<BrickEntry> entries_;  // offsets into the spool until finish()
    ValueRange range_;
};

}  // namespace tamr
