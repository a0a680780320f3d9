#pragma once
// A least-recently-used cache of decoded bricks under a byte budget, shared by threads
// (extraction now, the renderer's CPU path later). Entries are immutable once in.

#include <cstdint>
#include <functional>
#include <list>
#include <memory>
#include <mutex>
#include <unordered_map>

#include "tamr/tensor/tensor.hpp"

namespace tamr {

class DecodedBrickCache {
public:
    struct Key {
        std::uint64_t node = 0;
        std::uint32_t rank = 0;
        friend bool operator==(const Key&, const Key&) = default;
    };
    struct Counters {
        std::uint64_t hits = 0, misses = 0, evictions = 0, bytes = 0, entries = 0;
    };
    using Brick = std::shared_ptr<const Tensor<float>>;

    /// `budget` bytes of decoded voxels at most (a brick larger than the budget is decoded
    /// and returned but not kept).
    explicit DecodedBrickCache(std::uint64_t budget) : budget_(budget) {}

    /// The cached brick, or `decode()` run (outside the lock) and its result kept. Thread safe;
    /// two threads missing the same key may both decode it (the first to finish is kept).
    Brick get(const Key& key, const std::function<Tensor<float>()>& decode);

    Counters counters() const;
    std::uint64_t budget() const { return budget_; }

private:
    struct Hash {
        std::size_t operator()(const Key& k) const { return std::hash<std::uint64_t>()(k.node * 131 + k.rank); }
    };
    struct Entry {
        Key key;
        Brick brick;
        std::uint64_t bytes;
    };
    std::uint64_t budget_;
    mutable std::mutex mutex_;
    std::list<Entry> lru_;  // most recent first
    std::unordered_map<Key, std::list<Entry>::iterator, Hash> index_;
    Counters counters_;
};

}  // namespace tamr
