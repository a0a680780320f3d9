#include "level_slices.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cassert>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <span>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/core/temporary_file.hpp"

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
    // In $TMPDIR (std::tmpfile would take /tmp whatever TMPDIR says), unlinked at once.
    const char* dir = std::getenv("TMPDIR");
    const std::string folder = dir && *dir ? dir : "/tmp";
    std::string name = folder + "/tamr-slices-XXXXXX";
    fd_ = ::mkostemp(name.data(), O_CLOEXEC);
    if (fd_ < 0) throw IoError("cannot create a temporary file in " + folder + " (TMPDIR): " + std::strerror(errno));
    ::unlink(name.c_str());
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
        write_fully_at(fd_, data + wx * row, floats * sizeof(float), offset, "a temporary file (TMPDIR)");
    });
}

void SliceFile::read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out) {
    for_runs(z, x0, y0, wx, wy, [&](std::uint64_t offset, std::size_t row, std::size_t floats) {
        read_fully_at(fd_, out + wx * row, floats * sizeof(float), offset, "back a temporary file (TMPDIR)");
    });
}

void LevelInput::read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out) {
    if (own && z >= own->first() && z < own->end()) return own->read_rect(z, x0, y0, wx, wy, out);
    for (const Range& r : received_ranges)
        if (z >= r.first && z < r.second) return received->read_rect(z, x0, y0, wx, wy, out);
    throw Error("level-by-level build: slice " + std::to_string(z) + " of a level reached no rank");
}

LevelInput exchange_level_slices(Communicator& comm, const Octree& octree, std::size_t l, SliceFile& mine) {
    const int ranks = comm.size(), me = comm.rank();
    const Dims3& d = octree.level_dims(l);
    const std::size_t plane = d[0] * d[1];
    const std::size_t rows = octree.grid(l)[2], parent_rows = octree.grid(l - 1)[2];
    const auto overlap = [](Range x, Range y) {
        const std::size_t begin = std::max(x.first, y.first), end = std::min(x.second, y.second);
        return Range{begin, std::max(begin, end)};
    };
    // What rank p sends rank q: the slices p's rows of level l - 1 produced that q's rows read.
    const auto piece = [&](int p, int q) {
        if (p == q) return Range{0, 0};
        const auto [pa, pb] = level_rows(parent_rows, ranks, p);
        const auto [qa, qb] = level_rows(rows, ranks, q);
        return overlap(produced_slices(octree, l, pa, pb), needed_slices(octree, l, qa, qb));
    };
    // Rounds of one slice per pair; every rank computes the same count.
    std::size_t rounds = 0;
    for (int p = 0; p < ranks; ++p)
        for (int q = 0; q < ranks; ++q) rounds = std::max(rounds, piece(p, q).second - piece(p, q).first);
    LevelInput in;
    in.own = &mine;
    const auto [a, b] = level_rows(rows, ranks, me);
    const Range needed = needed_slices(octree, l, a, b);
    for (int p = 0; p < ranks; ++p)
        if (const Range r = piece(p, me); r.second > r.first) in.received_ranges.push_back(r);
    if (!in.received_ranges.empty()) in.received = std::make_unique<SliceFile>(d[0], d[1], needed.first, needed.second - needed.first);
    const auto group = static_cast<std::size_t>(ranks);
    std::vector<std::vector<float>> outgoing(group), incoming(group);
    std::vector<std::span<const unsigned char>> send(group);
    std::vector<std::span<unsigned char>> receive(group);
    for (std::size_t k = 0; k < rounds; ++k) {
        for (int q = 0; q < ranks; ++q) {
            const std::size_t i = std::size_t(q);
            const Range out = piece(me, q), from = piece(q, me);
            send[i] = {};
            receive[i] = {};
            if (out.first + k < out.second) {
                outgoing[i].resize(plane);
                mine.read_rect(out.first + k, 0, 0, d[0], d[1], outgoing[i].data());
                send[i] = {reinterpret_cast<const unsigned char*>(outgoing[i].data()), plane * sizeof(float)};
            }
            if (from.first + k < from.second) {
                incoming[i].resize(plane);
                receive[i] = {reinterpret_cast<unsigned char*>(incoming[i].data()), plane * sizeof(float)};
            }
        }
        comm.exchange(send, receive);
        for (int p = 0; p < ranks; ++p) {
            const Range from = piece(p, me);
            if (from.first + k < from.second)
                in.received->write_rect(from.first + k, 0, 0, d[0], d[1], incoming[std::size_t(p)].data());
        }
    }
    return in;
}

}  // namespace tamr::detail
