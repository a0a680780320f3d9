#pragma once
// Reproducible containers (issue 18): the bricks of a row are computed in parallel and finish
// in any order; this keeps their payloads until the row is done and hands them to the real
// sink in position order, so the same input and options give the same bytes whatever the
// thread count. Memory: one row of encoded payloads. Internal to the hierarchy module.

#include <algorithm>
#include <mutex>
#include <tuple>
#include <vector>

#include "tamr/hierarchy/brick_sink.hpp"

namespace tamr::detail {

class RowOrderedSink {
public:
    explicit RowOrderedSink(BrickSink& sink) : sink_(sink) {}

    /// Keeps the payload (thread safe).
    void add_brick(const BrickId& brick, std::vector<unsigned char> payload, std::uint32_t rank,
                   const std::array<float, kMaxLodRanks>& lod_errors = {}, const BrickFloor& floor = {}) {
        std::lock_guard lock(mutex_);
        pending_.push_back({brick, std::move(payload), rank, lod_errors, floor});
    }
    /// Constant bricks have no payload: their place in the file does not depend on order.
    void add_constant_brick(const BrickId& brick, float value, const std::array<float, kMaxLodRanks>& lod_errors = {}) {
        sink_.add_constant_brick(brick, value, lod_errors);
    }
    /// Passes the row's payloads on, by (level, z, y, x) position. Call after the row's loop.
    void flush() {
        std::sort(pending_.begin(), pending_.end(), [](const Pending& a, const Pending& b) {
            return std::tuple(a.brick.level, a.brick.position[2], a.brick.position[1], a.brick.position[0]) <
                   std::tuple(b.brick.level, b.brick.position[2], b.brick.position[1], b.brick.position[0]);
        });
        for (const Pending& p : pending_) sink_.add_brick(p.brick, p.payload, p.rank, p.lod_errors, p.floor);
        pending_.clear();
    }

private:
    struct Pending {
        BrickId brick;
        std::vector<unsigned char> payload;
        std::uint32_t rank;
        std::array<float, kMaxLodRanks> lod_errors;
        BrickFloor floor;
    };
    BrickSink& sink_;
    std::mutex mutex_;
    std::vector<Pending> pending_;
};

}  // namespace tamr::detail
