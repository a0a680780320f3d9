#pragma once
// Editing the fields of a .tamr file's bytes and re-sealing its XXH3 checksums (docs/format.md),
// so a test or the fuzzer reaches the reader's field checks behind valid checksums. Header-only,
// for the store tests and fuzz/container_fuzzer.cpp.

#include <xxhash.h>

#include <cstdint>
#include <cstring>
#include <string>

namespace tamr::test {

struct ContainerBytes {
    // Header offsets (docs/format.md, "Header").
    static constexpr std::size_t kBorder = 92, kRank = 96, kLodCount = 104, kLodRanks = 108, kRange = 72,
                                 kIndexOffset = 148, kIndexBytes = 156, kPayloadOffset = 164, kBasesOffset = 180,
                                 kBasesBytes = 188, kBasesChecksum = 196, kIndexChecksum = 204, kHeaderChecksum = 504;
    // Index entry offsets (96 bytes each).
    static constexpr std::size_t kEntryBytes = 96, kEntryFlags = 4, kEntryRank = 20, kEntryOffset = 24, kEntrySize = 32,
                                 kEntryChecksum = 48;

    std::string bytes;

    template <class V>
    V get(std::size_t at) const {
        V v;
        std::memcpy(&v, bytes.data() + at, sizeof(V));
        return v;
    }
    template <class V>
    void put(std::size_t at, V v) {
        std::memcpy(bytes.data() + at, &v, sizeof(V));
    }
    /// True when the header's index offset and bytes lie inside the file (no overflow).
    bool index_inside() const {
        if (bytes.size() < 512) return false;
        const auto index = get<std::uint64_t>(kIndexOffset), index_bytes = get<std::uint64_t>(kIndexBytes);
        return index >= 512 && index <= bytes.size() && index_bytes <= bytes.size() - index;
    }
    std::uint64_t brick_count() const { return get<std::uint64_t>(kIndexBytes) / kEntryBytes; }
    std::size_t entry(std::uint64_t id) const { return static_cast<std::size_t>(get<std::uint64_t>(kIndexOffset) + id * kEntryBytes); }
    bool constant(std::uint64_t id) const { return get<std::uint32_t>(entry(id) + kEntryFlags) & 1u; }

    std::uint64_t hash(std::size_t at, std::size_t size) const {
        return size == 0 ? XXH3_64bits(nullptr, 0) : XXH3_64bits(bytes.data() + at, size);
    }
    /// Recomputes every payload's, the index's, the bases' and the header's checksum (the inner
    /// ones first: the index holds the payload checksums, the header the others). Offsets that
    /// leave the file are skipped.
    void reseal() {
        if (bytes.size() < 512) return;
        const auto index = get<std::uint64_t>(kIndexOffset), index_bytes = get<std::uint64_t>(kIndexBytes);
        if (index <= bytes.size() && index_bytes <= bytes.size() - index) {
            for (std::uint64_t id = 0; id < index_bytes / kEntryBytes; ++id) {
                // From the offset read once: an index laid over the header would otherwise
                // move itself as its checksums are written.
                const std::size_t e = static_cast<std::size_t>(index + id * kEntryBytes);
                const auto offset = get<std::uint64_t>(e + kEntryOffset), size = get<std::uint64_t>(e + kEntrySize);
                if (!(get<std::uint32_t>(e + kEntryFlags) & 1u) && offset <= bytes.size() && size <= bytes.size() - offset)
                    put(e + kEntryChecksum, hash(offset, size));
            }
            put(kIndexChecksum, hash(index, index_bytes));
        }
        const auto bases = get<std::uint64_t>(kBasesOffset), bases_bytes = get<std::uint64_t>(kBasesBytes);
        if (bases <= bytes.size() && bases_bytes <= bytes.size() - bases) put(kBasesChecksum, hash(bases, bases_bytes));
        put(kHeaderChecksum, hash(0, kHeaderChecksum));
    }
};

}  // namespace tamr::test
