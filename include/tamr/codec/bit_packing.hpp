#pragma once
// Fixed-width codes of 8, 12 or 16 bits packed into bytes, little endian: 8 bits one byte, 16
// bits two, 12 bits two codes in three bytes (the first code in the low 12 bits).

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace tamr {

/// Bytes that `count` codes of `bits` (8, 12 or 16) take.
std::size_t packed_size(std::size_t count, unsigned bits);

/// Appends the packed codes to `out`. Codes must fit in `bits` (asserted).
void pack_codes(std::span<const std::uint32_t> codes, unsigned bits, std::vector<unsigned char>& out);

/// Code i of a packed stream of `bits`-wide codes; the caller checks i < count.
inline std::uint32_t unpack_code(const unsigned char* packed, std::size_t i, unsigned bits) {
    switch (bits) {
        case 8: return packed[i];
        case 16: return std::uint32_t(packed[2 * i]) | (std::uint32_t(packed[2 * i + 1]) << 8);
        default: {  // 12
            const unsigned char* p = packed + 3 * (i / 2);
            const std::uint32_t word = std::uint32_t(p[0]) | (std::uint32_t(p[1]) << 8) | (std::uint32_t(p[2]) << 16);
            return (i % 2 == 0) ? (word & 0xfff) : (word >> 12);
        }
    }
}

}  // namespace tamr
