#include "tamr/hierarchy/octree.hpp"

#include <string>

#include "tamr/core/error.hpp"

namespace tamr {

Octree::Octree(const Dims3& dims, std::size_t inner, std::size_t border) : inner_(inner), border_(border) {
    if (inner < 1) throw InvalidArgument("octree: brick inner size must be at least 1");
    check_dims(dims, DType::f32, "octree");
    Dims3 d = dims;
    std::uint64_t first = 0;
    for (;;) {
        Level level;
        level.dims = d;
        for (std::size_t n = 0; n < 3; ++n) level.grid[n] = static_cast<std::uint32_t>((d[n] + inner - 1) / inner);
        level.first = first;
        first += std::uint64_t(level.grid[0]) * level.grid[1] * level.grid[2];
        levels_.push_back(level);
        if (level.grid[0] == 1 && level.grid[1] == 1 && level.grid[2] == 1) break;
        for (auto& x : d) x = (x + 1) / 2;
    }
}

std::uint64_t Octree::brick_count(std::size_t level) const {
    const auto& g = grid(level);
    return std::uint64_t(g[0]) * g[1] * g[2];
}

std::uint64_t Octree::total_bricks() const { return levels_.back().first + 1; }

std::uint64_t Octree::node_id(const BrickId& b) const {
    const auto& g = grid(b.level);
    for (std::size_t n = 0; n < 3; ++n)
        if (b.position[n] >= g[n]) throw InvalidArgument("octree: brick position outside the grid of level " + std::to_string(b.level));
    return levels_[b.level].first + b.position[0] + std::uint64_t(g[0]) * (b.position[1] + std::uint64_t(g[1]) * b.position[2]);
}

BrickId Octree::brick(std::uint64_t id) const {
    if (id >= total_bricks()) throw InvalidArgument("octree: node id " + std::to_string(id) + " outside the tree");
    std::size_t level = 0;
    while (level + 1 < levels_.size() && levels_[level + 1].first <= id) ++level;
    std::uint64_t rest = id - levels_[level].first;
    const auto& g = levels_[level].grid;
    BrickId b;
    b.level = static_cast<std::uint32_t>(level);
    b.position[0] = static_cast<std::uint32_t>(rest % g[0]);
    rest /= g[0];
    b.position[1] = static_cast<std::uint32_t>(rest % g[1]);
    b.position[2] = static_cast<std::uint32_t>(rest / g[1]);
    return b;
}

BrickId Octree::parent(const BrickId& b) const {
    if (b.level + 1 >= levels_.size()) throw InvalidArgument("octree: the root has no parent");
    BrickId p;
    p.level = b.level + 1;
    for (std::size_t n = 0; n < 3; ++n) p.position[n] = b.position[n] / 2;
    return p;
}

std::vector<BrickId> Octree::children(const BrickId& b) const {
    std::vector<BrickId> out;
    if (b.level == 0) return out;
    const auto& g = grid(b.level - 1);
    for (std::uint32_t dz = 0; dz < 2; ++dz)
        for (std::uint32_t dy = 0; dy < 2; ++dy)
            for (std::uint32_t dx = 0; dx < 2; ++dx) {
                const std::array<std::uint32_t, 3> p{2 * b.position[0] + dx, 2 * b.position[1] + dy, 2 * b.position[2] + dz};
                if (p[0] < g[0] && p[1] < g[1] && p[2] < g[2]) out.push_back({b.level - 1, p});
            }
    return out;
}

Box Octree::inner_box(const BrickId& b) const {
    const Dims3& d = level_dims(b.level);
    Box box;
    for (std::size_t n = 0; n < 3; ++n) {
        box.begin[n] = std::size_t(b.position[n]) * inner_;
        box.end[n] = std::min(d[n], box.begin[n] + inner_);
    }
    return box;
}

std::array<std::int64_t, 3> Octree::stored_origin(const BrickId& b) const {
    std::array<std::int64_t, 3> o{};
    for (std::size_t n = 0; n < 3; ++n) o[n] = std::int64_t(b.position[n]) * std::int64_t(inner_) - std::int64_t(border_);
    return o;
}

}  // namespace tamr
