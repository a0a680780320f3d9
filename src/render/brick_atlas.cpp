#include "tamr/render/brick_atlas.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr {

SlotCache::SlotCache(std::size_t slots) : slots_(slots) {
    if (slots == 0) throw InvalidArgument("brick cache: no slots");
    for (std::uint32_t s = 0; s < slots; ++s) slots_[s].lru = lru_.insert(lru_.end(), s), slots_[s].frame = 0;
}

std::optional<std::uint32_t> SlotCache::find(std::uint64_t key) const {
    const auto it = map_.find(key);
    if (it == map_.end()) return std::nullopt;
    return it->second;
}

std::optional<std::uint32_t> SlotCache::find_node(std::uint64_t node) const {
    std::optional<std::uint32_t> best;
    std::uint64_t best_key = 0;
    const auto [a, b] = by_node_.equal_range(node);
    for (auto it = a; it != b; ++it) {
        const std::uint64_t k = *slots_[it->second].key;
        if (!best || k > best_key) best = it->second, best_key = k;
    }
    return best;
}

void SlotCache::touch(std::uint32_t slot) {
    Slot& s = slots_.at(slot);
    s.frame = frame_;
    lru_.splice(lru_.end(), lru_, s.lru);
}

std::optional<std::uint32_t> SlotCache::allocate(std::uint64_t key) {
    if (map_.count(key)) throw InvalidArgument("brick cache: the brick is resident already");
    // The least recent slot; free slots carry frame 0 and sit at the front.
    const std::uint32_t slot = lru_.front();
    Slot& s = slots_[slot];
    if (s.frame == frame_) return std::nullopt;  // the least recent is this frame's: so is every slot
    if (s.key) {
        map_.erase(*s.key);
        const auto [a, b] = by_node_.equal_range(node_of(*s.key));
        for (auto it = a; it != b; ++it)
            if (it->second == slot) {
                by_node_.erase(it);
                break;
            }
    }
    s.key = key;
    map_[key] = slot;
    by_node_.emplace(node_of(key), slot);
    touch(slot);
    return slot;
}

std::optional<std::uint64_t> SlotCache::key_in(std::uint32_t slot) const { return slots_.at(slot).key; }

void SlotCache::clear() {
    map_.clear();
    by_node_.clear();
    for (Slot& s : slots_) s.key.reset(), s.frame = 0;
}

std::size_t SlotCache::used_this_frame() const {
    return static_cast<std::size_t>(std::count_if(slots_.begin(), slots_.end(), [&](const Slot& s) { return s.frame == frame_; }));
}

std::size_t BrickAtlas::slots_for(std::size_t slot_size, std::size_t budget_bytes, std::array<std::size_t, 3>& per_axis) {
    GLint max_size = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &max_size);
    const std::size_t limit = std::max<std::size_t>(1, std::size_t(std::max(max_size, 0)) / slot_size);
    const std::size_t slot_bytes = slot_size * slot_size * slot_size * 2;
    std::size_t wanted = budget_bytes / slot_bytes;
    wanted = std::min(wanted, limit * limit * limit);
    // A near-cubic arrangement whose product does not exceed the budget: start from the cube
    // root and grow x, then y while it fits.
    std::size_t edge = std::max<std::size_t>(1, static_cast<std::size_t>(std::cbrt(double(wanted))));
    while (edge > 1 && edge * edge * edge > wanted) --edge;
    per_axis = {std::min(edge, limit), std::min(edge, limit), std::min(edge, limit)};
    for (std::size_t n = 0; n < 2; ++n)
        while (per_axis[n] < limit && (per_axis[0] + (n == 0)) * (per_axis[1] + (n == 1)) * per_axis[2] <= wanted) ++per_axis[n];
    return wanted == 0 ? 0 : per_axis[0] * per_axis[1] * per_axis[2];
}

BrickAtlas::BrickAtlas(std::size_t slot_size, std::size_t budget_bytes, std::size_t min_slots)
    : slot_size_(slot_size), cache_([&] {
          const std::size_t n = slots_for(slot_size, budget_bytes, per_axis_);
          if (n < std::max<std::size_t>(1, min_slots))
              throw InvalidArgument("GPU budget of " + std::to_string(budget_bytes >> 20) + " MiB holds " + std::to_string(n) +
                                    " bricks of " + std::to_string(slot_size) + "^3 (2 bytes a voxel); at least " +
                                    std::to_string(std::max<std::size_t>(1, min_slots)) + " are needed");
          return n;
      }()) {
    glCreateTextures(GL_TEXTURE_3D, 1, &texture_);
    glTextureStorage3D(texture_, 1, GL_R16, GLsizei(per_axis_[0] * slot_size), GLsizei(per_axis_[1] * slot_size),
                       GLsizei(per_axis_[2] * slot_size));
    for (const GLenum wrap : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) glTextureParameteri(texture_, wrap, GL_CLAMP_TO_EDGE);
    glTextureParameteri(texture_, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTextureParameteri(texture_, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    if (glGetError() != GL_NO_ERROR) {
        glDeleteTextures(1, &texture_);
        throw Error("brick atlas: GL refuses a " + std::to_string(bytes() >> 20) + " MiB 3D texture (lower --gpu-budget)");
    }
}

BrickAtlas::~BrickAtlas() {
    if (texture_) glDeleteTextures(1, &texture_);
}

std::array<std::uint32_t, 3> BrickAtlas::slot_position(std::uint32_t slot) const {
    const std::size_t s = slot;
    return {std::uint32_t(s % per_axis_[0]), std::uint32_t(s / per_axis_[0] % per_axis_[1]),
            std::uint32_t(s / (per_axis_[0] * per_axis_[1]))};
}

std::size_t BrickAtlas::bytes() const { return cache_.size() * slot_size_ * slot_size_ * slot_size_ * 2; }

void BrickAtlas::write(std::uint32_t slot, const std::uint16_t* voxels) {
    const auto p = slot_position(slot);
    const auto s = GLint(slot_size_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTextureSubImage3D(texture_, 0, GLint(p[0]) * s, GLint(p[1]) * s, GLint(p[2]) * s, s, s, s, GL_RED, GL_UNSIGNED_SHORT, voxels);
}

void BrickAtlas::fill(std::uint32_t slot, std::uint16_t value) {
    const auto p = slot_position(slot);
    const auto s = GLint(slot_size_);
    glClearTexSubImage(texture_, 0, GLint(p[0]) * s, GLint(p[1]) * s, GLint(p[2]) * s, s, s, s, GL_RED, GL_UNSIGNED_SHORT, &value);
}

void BrickAtlas::copy(std::uint32_t from, const std::array<std::size_t, 3>& from_offset, std::uint32_t to,
                      const std::array<std::size_t, 3>& to_offset, const std::array<std::size_t, 3>& extent) {
    if (from == to) throw InvalidArgument("brick atlas: a copy within one slot");
    for (std::size_t n = 0; n < 3; ++n)
        if (from_offset[n] + extent[n] > slot_size_ || to_offset[n] + extent[n] > slot_size_)
            throw InvalidArgument("brick atlas: a copy beyond its slot");
    const auto a = slot_position(from), b = slot_position(to);
    const auto s = GLint(slot_size_);
    const auto at = [&](const std::array<std::uint32_t, 3>& p, const std::array<std::size_t, 3>& o, std::size_t n) {
        return GLint(p[n]) * s + GLint(o[n]);
    };
    glCopyImageSubData(texture_, GL_TEXTURE_3D, 0, at(a, from_offset, 0), at(a, from_offset, 1), at(a, from_offset, 2), texture_,
                       GL_TEXTURE_3D, 0, at(b, to_offset, 0), at(b, to_offset, 1), at(b, to_offset, 2), GLsizei(extent[0]),
                       GLsizei(extent[1]), GLsizei(extent[2]));
}

}  // namespace tamr
