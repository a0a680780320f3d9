#pragma once
// Editing the fields of a .tamr file's bytes and its index entries (zstd-compressed from container
// version 3) and re-sealing its XXH3 checksums (docs/format.md),
// so a test or the fuzzer reaches the reader's field checks behind valid checksums. Header-only,
// for the store tests and fuzz/container_fuzzer.cpp.

#include <xxhash.h>
#include <zstd.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <string>

namespace tamr::test {

struct ContainerBytes {
    // Header offsets (docs/format.md, "Header").
    static constexpr std::size_t kBorder = 92, kRank = 96, kLodCount = 104, kLodRanks = 108, kRange = 72,
                                 kIndexOffset = 148, kIndexBytes = 156, kPayloadOffset = 164, kBasesOffset = 180,
                                 kBasesBytes = 188, kBasesChecksum = 196, kIndexChecksum = 204, kFileSize = 212,
                                 kHeaderChecksum = 504, kVersion = 8, kBrickCount = 140;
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
    /// The index entries, 96 bytes each: as stored (versions 1, 2) or decompressed (version 3),
    /// read once; empty where the header's index is not inside the file or does not decompress.
    /// Edits (entry_put) go back into the file at reseal(). Read before editing the version field.
    std::string& entries() {
        if (entries_read_) return entries_;
        entries_read_ = true;
        if (!index_inside()) return entries_;
        const auto at = static_cast<std::size_t>(get<std::uint64_t>(kIndexOffset)), size = static_cast<std::size_t>(get<std::uint64_t>(kIndexBytes));
        entries_from_ = {at, size};
        if (get<std::uint32_t>(kVersion) < 3) return entries_ = bytes.substr(at, size);
        // At most the header's brick count of entries, and 64 MiB (a fuzzed frame may claim more).
        const unsigned long long content = ZSTD_getFrameContentSize(bytes.data() + at, size);
        const std::uint64_t most = std::min<std::uint64_t>(get<std::uint64_t>(kBrickCount), (std::uint64_t{1} << 26) / kEntryBytes) * kEntryBytes;
        if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN || content > most) return entries_;
        entries_.resize(static_cast<std::size_t>(content));
        const std::size_t n = ZSTD_decompress(entries_.data(), entries_.size(), bytes.data() + at, size);
        if (ZSTD_isError(n) || n != entries_.size()) entries_.clear();
        return entries_;
    }
    std::uint64_t brick_count() { return entries().size() / kEntryBytes; }
    template <class V>
    V entry_get(std::uint64_t id, std::size_t field) {
        V v;
        std::memcpy(&v, entries().data() + id * kEntryBytes + field, sizeof(V));
        return v;
    }
    template <class V>
    void entry_put(std::uint64_t id, std::size_t field, V v) {
        std::memcpy(entries().data() + id * kEntryBytes + field, &v, sizeof(V));
    }
    bool constant(std::uint64_t id) { return entry_get<std::uint32_t>(id, kEntryFlags) & 1u; }

    std::uint64_t hash(std::size_t at, std::size_t size) const {
        return size == 0 ? XXH3_64bits(nullptr, 0) : XXH3_64bits(bytes.data() + at, size);
    }
    /// Recomputes every payload's checksum in the entries and writes the index back as the
    /// header's version stores it (zstd from version 3: the sections after it move, and the
    /// header's bases offset, file size and the footer follow); then the index's, the bases' and
    /// the header's checksums. Offsets that leave the file are skipped.
    void reseal() {
        if (bytes.size() < 512) return;
        std::string& e = entries();
        // Written back only where the header still points where they were read (a fuzzed
        // index offset or size stays as edited).
        const bool moved = entries_from_[0] != get<std::uint64_t>(kIndexOffset) || entries_from_[1] != get<std::uint64_t>(kIndexBytes);
        if (index_inside() && !e.empty() && !moved) {
            for (std::uint64_t id = 0; id < e.size() / kEntryBytes; ++id) {
                const auto offset = entry_get<std::uint64_t>(id, kEntryOffset), size = entry_get<std::uint64_t>(id, kEntrySize);
                if (!constant(id) && offset <= bytes.size() && size <= bytes.size() - offset)
                    entry_put(id, kEntryChecksum, hash(static_cast<std::size_t>(offset), static_cast<std::size_t>(size)));
            }
            write_index(e);
        }
        if (index_inside()) put(kIndexChecksum, hash(static_cast<std::size_t>(get<std::uint64_t>(kIndexOffset)),
                                                     static_cast<std::size_t>(get<std::uint64_t>(kIndexBytes))));
        const auto bases = get<std::uint64_t>(kBasesOffset), bases_bytes = get<std::uint64_t>(kBasesBytes);
        if (bases <= bytes.size() && bases_bytes <= bytes.size() - bases) put(kBasesChecksum, hash(bases, bases_bytes));
        put(kHeaderChecksum, hash(0, kHeaderChecksum));
    }

    // The entries in place of the index, stored as the header's version stores them.
    void write_index(const std::string& e) {
        std::string stored = e;
        if (get<std::uint32_t>(kVersion) >= 3) {
            stored.resize(ZSTD_compressBound(e.size()));
            const std::size_t n = ZSTD_compress(stored.data(), stored.size(), e.data(), e.size(), 9);
            if (ZSTD_isError(n)) return;
            stored.resize(n);
        }
        splice_index(stored);
    }
    /// `stored` in place of the stored index (as it is: no compression), the sections after it
    /// moved and the header's index bytes, bases offset and file size and the footer following.
    /// The entries are not read again (nothing is written back at reseal()).
    void replace_index(const std::string& stored) {
        entries_read_ = true;
        entries_.clear();
        splice_index(stored);
    }
    void splice_index(const std::string& stored) {
        const auto at = static_cast<std::size_t>(get<std::uint64_t>(kIndexOffset)), old = static_cast<std::size_t>(get<std::uint64_t>(kIndexBytes));
        const auto moved = static_cast<std::int64_t>(stored.size()) - static_cast<std::int64_t>(old);
        bytes.replace(at, old, stored);
        put(kIndexBytes, static_cast<std::uint64_t>(stored.size()));
        entries_from_ = {at, stored.size()};
        if (moved == 0) return;
        // A bases offset inside the old file, after the index, moves with it (unsigned: a fuzzed
        // offset may be anything).
        const auto bases = get<std::uint64_t>(kBasesOffset);
        if (bases >= at + old && bases <= bytes.size() - std::uint64_t(moved)) put(kBasesOffset, bases + std::uint64_t(moved));
        if (get<std::uint64_t>(kFileSize) == bytes.size() - std::uint64_t(moved)) put(kFileSize, static_cast<std::uint64_t>(bytes.size()));
        if (bytes.size() >= 16 && bytes.compare(bytes.size() - 16, 8, "TAMREND\n") == 0)
            put(bytes.size() - 8, static_cast<std::uint64_t>(bytes.size()));
    }
    // entries(), once read (public: the struct stays an aggregate, ContainerBytes{bytes}).
    std::string entries_;
    bool entries_read_ = false;
    std::array<std::uint64_t, 2> entries_from_{0, 0};  // the stored index they were read from
};

}  // namespace tamr::test
