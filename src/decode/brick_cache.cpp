#include "tamr/decode/brick_cache.hpp"

namespace tamr {

DecodedBrickCache::Brick DecodedBrickCache::get(const Key& key, const std::function<Tensor<float>()>& decode) {
    {
        std::lock_guard lock(mutex_);
        const auto it = index_.find(key);
        if (it != index_.end()) {
            lru_.splice(lru_.begin(), lru_, it->second);
            ++counters_.hits;
            return it->second->brick;
        }
        ++counters_.misses;
    }
    auto brick = std::make_shared<const Tensor<float>>(decode());
    const std::uint64_t bytes = brick->numel() * sizeof(float);
    std::lock_guard lock(mutex_);
    if (const auto it = index_.find(key); it != index_.end()) return it->second->brick;
    if (bytes > budget_) return brick;
    while (counters_.bytes + bytes > budget_ && !lru_.empty()) {
        counters_.bytes -= lru_.back().bytes;
        index_.erase(lru_.back().key);
        lru_.pop_back();
        ++counters_.evictions;
    }
    lru_.push_front({key, brick, bytes});
    index_[key] = lru_.begin();
    counters_.bytes += bytes;
    counters_.entries = lru_.size();
    return brick;
}

DecodedBrickCache::Counters DecodedBrickCache::counters() const {
    std::lock_guard lock(mutex_);
    Counters c = counters_;
    c.entries = lru_.size();
    return c;
}

}  // namespace tamr
