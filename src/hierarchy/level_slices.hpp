#pragma once
// Internal to the hierarchy module: what one octree level hands the next in a level-by-level
// build (tiled and distributed, both models; issue 18, docs/cluster.md). A rank owns a
// contiguous range of every level's brick rows (level_rows); the slices its rows produce for
// the next level go to a SliceFile; before that level starts the ranks exchange the slices
// their neighbours' rows read across the range boundaries (exchange_level_slices), so no rank
// re-reads anything and no slice is produced twice.
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

#include "tamr/core/communicator.hpp"
#include "tamr/hierarchy/octree.hpp"

namespace tamr::detail {

using Range = std::pair<std::size_t, std::size_t>;  // [first, second)

/// Rows [a, b) of `rows` for rank `me` of `ranks`: contiguous, in rank order, balanced.
inline Range level_rows(std::size_t rows, int ranks, int me) {
    return {rows * std::size_t(me) / std::size_t(ranks), rows * std::size_t(me + 1) / std::size_t(ranks)};
}

/// The slices of level l that rows [a, b) read, borders included.
Range needed_slices(const Octree& octree, std::size_t l, std::size_t a, std::size_t b);

/// The slices of level l (>= 1) that rows [a, b) of level l - 1 produce (pairs of their inner
/// slices: the inner edge is even).
Range produced_slices(const Octree& octree, std::size_t l, std::size_t a, std::size_t b);

/// Slices of one level in a temporary file (TMPDIR), read and written by rectangle. Unlinked:
/// gone when closed or when the process dies.
class SliceFile {
public:
    SliceFile(std::size_t width, std::size_t height, std::size_t first, std::size_t count);
    ~SliceFile();
    SliceFile(const SliceFile&) = delete;
    SliceFile& operator=(const SliceFile&) = delete;

    std::size_t first() const { return first_; }
    std::size_t end() const { return first_ + count_; }
    void write_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, const float* data);
    void read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out);

private:
    template <class F>
    void for_runs(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, F&& f);
    std::size_t width_, height_, first_, count_;
    int fd_ = -1;
};

/// Level l's slices a rank's rows need: its own SliceFile's, and the others' sent to it (kept
/// in a SliceFile of their own: memory does not grow with what neighbours send).
struct LevelInput {
    SliceFile* own = nullptr;
    std::unique_ptr<SliceFile> received;
    std::vector<Range> received_ranges;

    /// The rectangle [x0, x0 + wx) x [y0, y0 + wy) of slice z; throws Error when no rank has it.
    void read_rect(std::size_t z, std::size_t x0, std::size_t y0, std::size_t wx, std::size_t wy, float* out);
};

/// Collective, before level l (>= 1) starts: every rank sends the slices of `mine` (what its
/// rows of level l - 1 produced) that other ranks' rows of level l need, and gets those it needs,
/// one slice per pair of ranks at a time (memory: a slice per neighbour).
LevelInput exchange_level_slices(Communicator& comm, const Octree& octree, std::size_t l, SliceFile& mine);

}  // namespace tamr::detail
