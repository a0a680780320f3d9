#pragma once
// A brick payload checked against what its container says of it. A checksum proves the bytes are
// the writer's, not that the writer was tamr: the index entry, the header and the payload must
// agree before a decoder trusts any of them.

#include <cstdint>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/store/container.hpp"

namespace tamr {

/// Throws FormatError naming the container and the brick unless the parsed `payload` of brick
/// `node_id` fits: its kind is the container's model, every per-mode rank is in [1, the
/// header's rank], the entry's rank is the largest of them (payloads may keep fewer columns in
/// some modes), model 1 factors have the brick's size in every mode, and a model-2 core refers
/// to the bases of its own brick (its rows against the bases block: the decoder's check).
void check_payload_fits_entry(const ContainerReader& reader, std::uint64_t node_id, const BrickPayload& payload);

}  // namespace tamr
