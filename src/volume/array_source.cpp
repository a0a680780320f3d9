#include "tamr/volume/array_source.hpp"

#include <algorithm>
#include <cstdint>
#include <numeric>

#include "tamr/core/error.hpp"

namespace tamr {

ArrayView ArrayView::contiguous(const void* data, DType dtype, const Dims3& dims) {
    ArrayView a;
    a.data = data;
    a.dtype = dtype;
    a.dims = dims;
    a.strides = {1, std::ptrdiff_t(dims[0]), std::ptrdiff_t(dims[0] * dims[1])};
    return a;
}

namespace {

template <typename S>
void gather(const ArrayView& a, const Box& box, float* out) {
    const S* base = static_cast<const S*>(a.data);
    const Dims3 size = box.size();
    float* o = out;
    for (std::size_t z = box.begin[2]; z < box.end[2]; ++z)
        for (std::size_t y = box.begin[1]; y < box.end[1]; ++y) {
            const S* row = base + std::ptrdiff_t(y) * a.strides[1] + std::ptrdiff_t(z) * a.strides[2];
            if (a.strides[0] == 1) {
                const S* p = row + box.begin[0];
                for (std::size_t x = 0; x < size[0]; ++x) o[x] = static_cast<float>(p[x]);
            } else {
                for (std::size_t x = 0; x < size[0]; ++x) o[x] = static_cast<float>(row[std::ptrdiff_t(box.begin[0] + x) * a.strides[0]]);
            }
            o += size[0];
        }
}

class ArraySource final : public VolumeSource {
public:
    ArraySource(const ArrayView& array, VolumeInfo info, std::string name) : VolumeSource(std::move(info), std::move(name)), array_(array) {}

protected:
    void do_read_slab(std::size_t z0, std::size_t depth, float* out) override {
        do_read_box(Box{{0, 0, z0}, {info_.dims[0], info_.dims[1], z0 + depth}}, out);
    }
    void do_read_box(const Box& box, float* out) override {
        switch (array_.dtype) {
            case DType::u8: return gather<std::uint8_t>(array_, box, out);
            case DType::i8: return gather<std::int8_t>(array_, box, out);
            case DType::u16: return gather<std::uint16_t>(array_, box, out);
            case DType::i16: return gather<std::int16_t>(array_, box, out);
            case DType::u32: return gather<std::uint32_t>(array_, box, out);
            case DType::i32: return gather<std::int32_t>(array_, box, out);
            case DType::f32: return gather<float>(array_, box, out);
            case DType::f64: return gather<double>(array_, box, out);
        }
    }

private:
    ArrayView array_;
};

}  // namespace

std::unique_ptr<VolumeSource> make_array_source(const ArrayView& array, std::string name) {
    check_dims(array.dims, array.dtype, name);
    if (!array.data) throw InvalidArgument(name + ": no data");
    // Distinct voxels at distinct elements: sorted by |stride|, each stride reaches past the
    // extent of the faster axes.
    std::array<std::size_t, 3> order{0, 1, 2};
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        return std::abs(array.strides[a]) < std::abs(array.strides[b]);
    });
    std::uint64_t extent = 1;
    for (const std::size_t n : order) {
        const std::uint64_t s = static_cast<std::uint64_t>(std::abs(array.strides[n]));
        if (array.dims[n] > 1 && s < extent)
            throw InvalidArgument(name + ": strides " + std::to_string(array.strides[0]) + "," + std::to_string(array.strides[1]) +
                                  "," + std::to_string(array.strides[2]) + " make voxels overlap");
        if (array.dims[n] > 1) extent = s * array.dims[n];
    }
    VolumeInfo info;
    info.dims = array.dims;
    info.dtype = array.dtype;
    info.spacing = array.spacing;
    info.format = "array";
    return std::make_unique<ArraySource>(array, std::move(info), std::move(name));
}

}  // namespace tamr
