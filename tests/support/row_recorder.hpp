#pragma once
// A BrickSink that records the order in which a builder completes its rows (one entry per run
// of bricks of one row): what bricked_row_order and global_row_order must reproduce.

#include <mutex>
#include <vector>

#include "tamr/hierarchy/bricked_builder.hpp"

namespace tamr::test {

struct RowRecorder final : BrickSink {
    std::vector<RowId> rows;
    std::mutex mutex;
    void record(const BrickId& b) {
        std::lock_guard lock(mutex);
        const RowId row{b.level, b.position[2]};
        if (rows.empty() || !(rows.back() == row)) rows.push_back(row);
    }
    void add_brick(const BrickId& b, std::span<const unsigned char>, std::uint32_t, const std::array<float, kMaxLodRanks>&,
                   const BrickFloor&) override {
        record(b);
    }
    void add_constant_brick(const BrickId& b, float, const std::array<float, kMaxLodRanks>&) override { record(b); }
    void set_range(const ValueRange&) override {}
    void set_bases(std::span<const unsigned char>) override {}
};

}  // namespace tamr::test
