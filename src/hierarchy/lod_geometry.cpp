#include "tamr/hierarchy/lod_geometry.hpp"

#include <algorithm>
#include <cmath>

#include "tamr/hierarchy/global_bases.hpp"

namespace tamr {

std::array<std::size_t, 2> brick_fine_rows(const Octree& octree, std::size_t level, std::size_t mode, std::size_t index) {
    const std::size_t span = octree.inner() << level;
    return {index * span, std::min(octree.dims()[mode], (index + 1) * span)};
}

LodTaps lod_taps(const Octree& octree, std::size_t level, std::size_t mode, std::size_t index) {
    LodTaps t;
    t.fine = brick_fine_rows(octree, level, mode, index);
    const auto b = GlobalBases::block_rows(octree, level, mode, index);
    t.block_first = b[0];
    const double scale = double(std::size_t(1) << level);
    for (std::size_t x = t.fine[0]; x < t.fine[1]; ++x) {
        // Samples clamp to the block, whose borders hold the neighbours at every inner edge and
        // which ends where the volume does.
        const double c = (double(x) + 0.5) / scale - 0.5, c0 = std::floor(c);
        const auto row = [&](double v) {
            return static_cast<std::size_t>(std::clamp<double>(v, double(b[0]), double(b[1] - 1)) - double(b[0]));
        };
        t.lo.push_back(row(c0));
        t.hi.push_back(row(c0 + 1));
        t.weight.push_back(c - c0);
    }
    return t;
}

ApronCopy apron_copy(const Octree& octree, const std::array<int, 3>& d) {
    const std::size_t size = octree.brick_size(), inner = octree.inner(), border = octree.border();
    ApronCopy c;
    for (std::size_t n = 0; n < 3; ++n) {
        if (d[n] == 0) c.to[n] = c.from[n] = border, c.extent[n] = inner;
        if (d[n] > 0) c.to[n] = size - border, c.from[n] = border, c.extent[n] = border;
        if (d[n] < 0) c.to[n] = 0, c.from[n] = inner, c.extent[n] = border;
    }
    return c;
}

}  // namespace tamr
