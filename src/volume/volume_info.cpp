#include "tamr/volume/volume_info.hpp"

#include <limits>

#include "tamr/core/error.hpp"

namespace tamr {

void check_dims(const Dims3& dims, DType type, const std::string& what) {
    for (std::size_t n = 0; n < 3; ++n)
        if (dims[n] == 0)
            throw InvalidArgument(what + ": dim " + std::to_string(n + 1) + " is zero (dims " + dims_to_string(dims) + ")");
    const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max() / 8;
    std::uint64_t voxels = 1;
    for (std::size_t n = 0; n < 3; ++n) {
        if (dims[n] > limit / voxels)
            throw InvalidArgument(what + ": dims " + dims_to_string(dims) + " overflow 64-bit sizes");
        voxels *= dims[n];
    }
    (void)type;
}

std::string dims_to_string(const Dims3& dims) {
    return std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]);
}

}  // namespace tamr
