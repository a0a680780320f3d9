#include "level_slices.hpp"

#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <span>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr::detail {

Range needed_slices(const Octree& octree, std::size_t l, std::size_t a, std::size_t b) {
    if (a >= b) return {0, 0};
    const std::size_t inner = octree.inner(), border = octree.border(), depth = octree.level_dims(l)[2];
    return {a * inner > border ? a * inner - border : 0, std::min(depth, b * inner + border)};
}

Range produced_slices(const Octree& octree, std::size_t l, std::size_t a, std::size_t b) {
    const std::size_t half = octree.inner() / 2, depth = octree.level_dims(l)[2];
    return {std::min(depth, a * half), std::min(depth, b * half)};
}

SliceFile::SliceFile(std::size_t width, std::size_t height, std::size_t first, std::size_t count)
    : width_(width), height_(height), first_(first), count_(count) {
    std::FILE* f = std::tmpfile();
    if (!f) throw IoError(std::string("cannot create a temporary file (TMPDIR): ") + std::strerror(errno));
    fd_ = ::dup(::fileno(f));
    std::fclose(f);
    if (fd_ < 0) throw IoError(std::string("cannot keep a temporary file open: ") + std::strerror(errno));
}

SliceFile::~SliceFile() {
    if (fd_ >= 0) ::close(fd_);
}

// f(byte offset, first row of the rectangle, floats) for each contiguous run of the file.
template <class F>
void SliceFile::for_runs(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, F&& f) {
    assert(z >= first_ && z < end() && x0 + wx <= width_ && y0 + wy <= height_);
    const std::uint64_t slice = std::uint64_t(width_) * height_ * (z - first_);
    if (wx == width_) return f(sizeof(float) * (slice + std::uint64_t(width_) * y0), 0, wx * wy);
    for (std::size_t y = 0; y < wy; ++y) f(sizeof(float) * (slice + std::uint64_t(width_) * (y0 + y) + x0), y, wx);
}

void SliceFile::write_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, const float* data) {
    for_runs(z, x0, y0, wx, wy, [&](std::uint64_t offset, std::size_t row, std::size_t floats) {
        auto* p = reinterpret_cast<const unsigned char*>(data + wx * row);
        for (std::size_t size = floats * sizeof(float); size > 0;) {
            const ssize_t n = ::pwrite(fd_, p, size, static_cast<off_t>(offset));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) throw IoError(std::string("cannot write a temporary file (TMPDIR): ") + std::strerror(errno));
            p += n, offset += std::uint64_t(n), size -= std::size_t(n);
        }
    });
}

void SliceFile::read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out) {
    for_runs(z, x0, y0, wx, wy, [&](std::uint64_t offset, std::size_t row, std::size_t floats) {
        auto* p = reinterpret_cast<unsigned char*>(out + wx * row);
        for (std::size_t size = floats * sizeof(float); size > 0;) {
            const ssize_t n = ::pread(fd_, p, size, static_cast<off_t>(offset));
            if (n < 0 && errno == EINTR) continue;
            if (n <= 0) throw IoError("cannot read back a temporary file of a level-by-level build");
            p += n, offset += std::uint64_t(n), size -= std::size_t(n);
        }
    });
}

void LevelInput::read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out) {
    if (own && z >= own->first() && z < own->end()) return own->read_rect(z, x0, y0, wx, wy, out);
    for (const auto& [first, slices] : received)
        if (z >= first && (z - first) * plane < slices.size()) {
            const float* s = slices.data() + (z - first) * plane;
            for (std::size_t y = 0; y < wy; ++y) std::copy_n(s + width * (y0 + y) + x0, wx, out + wx * y);
            return;
        }
    throw Error("level-by-level build: slice " + std::to_string(z) + " of a level reached no rank");
}

LevelInput exchange_level_slices(Communicator& comm, const Octree& octree, std::size_t l, SliceFile& mine) {
    const int ranks = comm.size(), me = comm.rank();
    const Dims3& d = octree.level_dims(l);
    const auto [a, b] = level_rows(octree.grid(l)[2], ranks, me);
    LevelInput in;
    in.own = &mine;
    in.plane = d[0] * d[1];
    in.width = d[0];
    const std::size_t parent_rows = octree.grid(l - 1)[2];
    const auto overlap = [](Range x, Range y) {
        const std::size_t begin = std::max(x.first, y.first), end = std::min(x.second, y.second);
        return Range{begin, std::max(begin, end)};
    };
    const auto group = static_cast<std::size_t>(ranks);
    std::vector<std::vector<float>> outgoing(group), incoming(group);
    std::vector<std::span<const unsigned char>> send(group);
    std::vector<std::span<unsigned char>> receive(group);
    std::vector<std::size_t> first(group, 0);
    const Range produced{mine.first(), mine.end()};
    for (int q = 0; q < ranks; ++q) {
        const std::size_t k = std::size_t(q);
        if (q == me) continue;
        const auto [qa, qb] = level_rows(octree.grid(l)[2], ranks, q);
        const auto piece = overlap(produced, needed_slices(octree, l, qa, qb));
        outgoing[k].resize((piece.second - piece.first) * in.plane);
        for (std::size_t z = piece.first; z < piece.second; ++z)
            mine.read_rect(z, 0, 0, d[0], d[1], outgoing[k].data() + (z - piece.first) * in.plane);
        send[k] = {reinterpret_cast<const unsigned char*>(outgoing[k].data()), outgoing[k].size() * sizeof(float)};
        const auto [pa, pb] = level_rows(parent_rows, ranks, q);
        const auto from = overlap(produced_slices(octree, l, pa, pb), needed_slices(octree, l, a, b));
        first[k] = from.first;
        incoming[k].resize((from.second - from.first) * in.plane);
        receive[k] = {reinterpret_cast<unsigned char*>(incoming[k].data()), incoming[k].size() * sizeof(float)};
    }
    comm.exchange(send, receive);
    for (std::size_t k = 0; k < group; ++k)
        if (!incoming[k].empty()) in.received.emplace_back(first[k], std::move(incoming[k]));
    return in;
}

}  // namespace tamr::detail
