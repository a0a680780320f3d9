#include "tamr/volume/synthetic.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "tamr/core/error.hpp"
#include "tamr/core/thread_pool.hpp"

namespace tamr {

namespace {

void require_volume(const Shape& dims, const char* what) {
    if (dims.order() != 3) throw InvalidArgument(std::string(what) + ": dims must be X,Y,Z");
    for (std::size_t n = 0; n < 3; ++n)
        if (dims[n] == 0) throw InvalidArgument(std::string(what) + ": zero dim in " + dims.to_string());
}

// Sample position of index i on [-1, 1] (the centre for a single sample).
double coordinate(std::size_t i, std::size_t dim) {
    return dim > 1 ? -1.0 + 2.0 * static_cast<double>(i) / static_cast<double>(dim - 1) : 0.0;
}

}  // namespace

Tensor<float> marschner_lobb(const Shape& dims) {
    require_volume(dims, "marschner_lobb");
    constexpr double alpha = 0.25, f_m = 6.0;
    const double pi = std::numbers::pi;
    Tensor<float> v(dims);
    for (std::size_t z = 0; z < dims[2]; ++z)
        for (std::size_t y = 0; y < dims[1]; ++y)
            for (std::size_t x = 0; x < dims[0]; ++x) {
                const double px = coordinate(x, dims[0]), py = coordinate(y, dims[1]),
                             pz = coordinate(z, dims[2]);
                const double r = std::sqrt(px * px + py * py);
                const double rho = std::cos(2 * pi * f_m * std::cos(pi * r / 2));
                const double value = (1 - std::sin(pi * pz / 2) + alpha * (1 + rho)) / (2 * (1 + alpha));
                v(x, y, z) = static_cast<float>(value);
            }
    return v;
}

Tensor<float> blobs_volume(const Shape& dims, std::uint64_t seed) {
    require_volume(dims, "blobs_volume");
    struct Blob {
        double x, y, z, radius, weight;
    };
    std::mt19937_64 engine(seed);
    std::uniform_real_distribution<double> position(-0.8, 0.8), unit(0.0, 1.0);
    std::vector<Blob> blobs;
    // Three scales of structure: few large, more medium, many small blobs.
    for (auto [count, radius] : {std::pair{4, 0.35}, std::pair{12, 0.12}, std::pair{40, 0.04}})
        for (int i = 0; i < count; ++i)
            blobs.push_back({position(engine), position(engine), position(engine),
                             radius * (0.6 + 0.8 * unit(engine)), 0.3 + 0.7 * unit(engine)});
    Tensor<float> v(dims);
    // One task per z slice, each with its own noise stream so the result is independent of
    // the thread count.
    default_thread_pool().parallel_for(dims[2], [&](std::size_t z) {
        std::mt19937_64 slice_engine(seed * 1000003 + z);
        std::normal_distribution<double> noise(0.0, 0.01);
        for (std::size_t y = 0; y < dims[1]; ++y)
            for (std::size_t x = 0; x < dims[0]; ++x) {
                const double px = coordinate(x, dims[0]), py = coordinate(y, dims[1]),
                             pz = coordinate(z, dims[2]);
                double value = 0;
                for (const Blob& b : blobs) {
                    const double d2 = (px - b.x) * (px - b.x) + (py - b.y) * (py - b.y) + (pz - b.z) * (pz - b.z);
                    value += b.weight * std::exp(-d2 / (2 * b.radius * b.radius));
                }
                // A thin spherical shell of radius 0.9.
                const double r = std::sqrt(px * px + py * py + pz * pz);
                value += 0.5 * std::exp(-(r - 0.9) * (r - 0.9) / (2 * 0.02 * 0.02));
                v(x, y, z) = static_cast<float>(value + noise(slice_engine));
            }
    });
    return v;
}

}  // namespace tamr
