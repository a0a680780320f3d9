#include "tamr/store/payload_check.hpp"

#include <algorithm>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr {

void check_payload_fits_entry(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload) {
    const BrickEntry& e = reader.entry(node_id);
    const ContainerHeader& h = reader.header();
    const std::string where = reader.name() + ": brick " + std::to_string(node_id);
    const bool global = h.model == ModelType::global;
    if (payload.kind() != (global ? PayloadKind::core_only : PayloadKind::factors_and_core))
        throw FormatError(where + ": a " + (global ? "model-1" : "model-2") + " payload in a " +
                          (global ? "model-2" : "model-1") + " container");
    const auto& ranks = payload.ranks();
    const auto& dims = payload.dims();
    const std::uint32_t largest = *std::max_element(ranks.begin(), ranks.end());
    for (std::size_t n = 0; n < 3; ++n)
        if (ranks[n] < 1 || ranks[n] > h.rank)
            throw FormatError(where + ": payload rank " + std::to_string(ranks[n]) + " in mode " + std::to_string(n + 1) +
                              " outside [1, " + std::to_string(h.rank) + "] (the header's rank)");
    if (e.rank != largest)
        throw FormatError(where + ": the index says rank " + std::to_string(e.rank) + ", its payload has rank " +
                          std::to_string(largest));
    const std::size_t size = reader.octree().brick_size();
    for (std::size_t n = 0; n < 3 && !global; ++n)
        if (dims[n] != size)
            throw FormatError(where + ": payload of " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" +
                              std::to_string(dims[2]) + " voxels in a container of " + std::to_string(size) + "^3 bricks");
    if (global) {
        // Its rows are its bases block's (fewer at the volume's faces); the decoder checks them.
        const BrickId id = reader.octree().brick(node_id);
        if (!(payload.base() == BaseReference{id.level, id.position}))
            throw FormatError(where + ": its core refers to the bases of another brick");
    }
}

}  // namespace tamr
