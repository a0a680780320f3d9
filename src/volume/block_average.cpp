#include "tamr/volume/block_average.hpp"

#include <algorithm>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

Dims3 block_average_dims(const Dims3& dims, std::size_t factor) {
    if (factor == 0) throw InvalidArgument("block average: factor 0");
    return {(dims[0] + factor - 1) / factor, (dims[1] + factor - 1) / factor, (dims[2] + factor - 1) / factor};
}

void block_average(std::span<const float* const> slices, std::size_t width, std::size_t height, std::size_t factor,
                   std::span<float> out) {
    const Dims3 o = block_average_dims({width, height, slices.size()}, factor);
    if (out.size() != o[0] * o[1] * o[2])
        throw InvalidArgument("block average: output of " + std::to_string(out.size()) + " floats, " +
                              std::to_string(o[0] * o[1] * o[2]) + " needed");
    const std::size_t f = factor;
    default_thread_pool().parallel_for(o[1] * o[2], [&](std::size_t task) {
        const std::size_t oy = task % o[1], oz = task / o[1];
        float* row = out.data() + o[0] * task;
        std::fill(row, row + o[0], 0.f);
        const std::size_t z1 = std::min(slices.size(), (oz + 1) * f), y1 = std::min(height, (oy + 1) * f);
        // Sums in z, y, x order, then one division by the block's voxel count.
        for (std::size_t z = oz * f; z < z1; ++z)
            for (std::size_t y = oy * f; y < y1; ++y) {
                const float* in = slices[z] + width * y;
                // row[x / f] += in[x] for x in order, without a division a sample.
                for (std::size_t ox = 0, x = 0; ox < o[0]; ++ox) {
                    float sum = row[ox];
                    for (const std::size_t end = std::min(width, x + f); x < end; ++x) sum += in[x];
                    row[ox] = sum;
                }
            }
        const std::size_t cyz = (z1 - oz * f) * (y1 - oy * f);
        for (std::size_t ox = 0; ox < o[0]; ++ox) {
            const std::size_t cx = std::min(width, (ox + 1) * f) - ox * f;
            row[ox] /= float(cx * cyz);
        }
    });
}

Tensor<float> block_average(TensorView<const float> volume, std::size_t factor) {
    if (volume.order() != 3) throw InvalidArgument("block average: an order-3 tensor, got order " + std::to_string(volume.order()));
    if (!volume.is_contiguous()) return block_average(Tensor<float>::from(volume).view(), factor);
    const std::size_t X = volume.dim(0), Y = volume.dim(1), Z = volume.dim(2);
    const Dims3 o = block_average_dims({X, Y, Z}, factor);
    std::vector<const float*> slices(Z);
    for (std::size_t z = 0; z < Z; ++z) slices[z] = volume.data() + X * Y * z;
    Tensor<float> out(Shape{o[0], o[1], o[2]}, uninitialized);
    block_average(slices, X, Y, factor, std::span(out.data(), out.numel()));
    return out;
}

}  // namespace tamr
