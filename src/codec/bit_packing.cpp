#include "tamr/codec/bit_packing.hpp"

#include <cassert>

namespace tamr {

std::size_t packed_size(std::size_t count, unsigned bits) {
    switch (bits) {
        case 8: return count;
        case 16: return 2 * count;
        default: return 3 * ((count + 1) / 2);
    }
}

void pack_codes(std::span<const std::uint32_t> codes, unsigned bits, std::vector<unsigned char>& out) {
    assert(bits == 8 || bits == 12 || bits == 16);
    out.reserve(out.size() + packed_size(codes.size(), bits));
    if (bits == 8) {
        for (auto c : codes) {
            assert(c < 256);
            out.push_back(static_cast<unsigned char>(c));
        }
    } else if (bits == 16) {
        for (auto c : codes) {
            assert(c < 65536);
            out.push_back(static_cast<unsigned char>(c & 0xff));
            out.push_back(static_cast<unsigned char>(c >> 8));
        }
    } else {
        for (std::size_t i = 0; i < codes.size(); i += 2) {
            const std::uint32_t a = codes[i], b = i + 1 < codes.size() ? codes[i + 1] : 0;
            assert(a < 4096 && b < 4096);
            const std::uint32_t word = a | (b << 12);
            out.push_back(static_cast<unsigned char>(word & 0xff));
            out.push_back(static_cast<unsigned char>((word >> 8) & 0xff));
            out.push_back(static_cast<unsigned char>(word >> 16));
        }
    }
}

}  // namespace tamr
