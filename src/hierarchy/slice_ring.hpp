#pragma once
// Internal to the model-2 builder: the z-slices of one octree level that are still needed, one
// buffer per slice (dropping old slices moves nothing; their buffers are reused). A slice is
// the level's whole plane or, in a tiled build, a window [x0, x0 + dims[0]) x [y0, y0 + dims[1])
// of it; dims[2] is the level's depth.
#include <cstddef>
#include <deque>
#include <vector>

#include "tamr/volume/volume_info.hpp"

namespace tamr::detail {

class SliceRing {
public:
    explicit SliceRing(const Dims3& dims) : dims_(dims) {}
    const Dims3& dims() const { return dims_; }
    std::size_t x0() const { return x0_; }
    std::size_t y0() const { return y0_; }
    /// Empty, its slices the window at (x0, y0) of width x height.
    void set_window(std::size_t x0, std::size_t y0, std::size_t width, std::size_t height) {
        drop_below(end());
        x0_ = x0, y0_ = y0, dims_[0] = width, dims_[1] = height;
    }
    std::size_t first() const { return first_; }
    std::size_t end() const { return first_ + slices_.size(); }
    std::size_t slice_size() const { return dims_[0] * dims_[1]; }
    /// Empty, its next slice `first` (buffers kept for reuse).
    void reset(std::size_t first) {
        drop_below(end());
        first_ = first;
    }
    /// Empty, its buffers freed.
    void release() {
        slices_.clear();
        free_.clear();
        free_.shrink_to_fit();
        first_ = 0;
    }
    /// A new last slice to fill (z = end() before the call).
    float* append() {
        std::vector<float> s;
        if (!free_.empty()) {
            s = std::move(free_.back());
            free_.pop_back();
        }
        s.resize(slice_size());
        slices_.push_back(std::move(s));
        return slices_.back().data();
    }
    const float* slice(std::size_t z) const { return slices_.at(z - first_).data(); }
    float* slice(std::size_t z) { return slices_.at(z - first_).data(); }
    /// Voxel (x, y, z) of the level (inside the window).
    const float* voxel(std::size_t x, std::size_t y, std::size_t z) const { return slice(z) + (x - x0_) + dims_[0] * (y - y0_); }
    void drop_below(std::size_t z) {
        while (first_ < z && !slices_.empty()) {
            free_.push_back(std::move(slices_.front()));
            slices_.pop_front();
            ++first_;
        }
    }

private:
    Dims3 dims_;
    std::size_t x0_ = 0, y0_ = 0;
    std::size_t first_ = 0;
    std::deque<std::vector<float>> slices_;
    std::vector<std::vector<float>> free_;
};

}  // namespace tamr::detail
