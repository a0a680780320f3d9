#pragma once
// A binary adaptive range coder (the carry-propagating scheme of Subbotin/LZMA: 32-bit range,
// 64-bit low, 12-bit probabilities) and, on top of it, an adaptive coder of signed integers.
// Beyond the thesis (its Sec. 8.1 names "encoding of quantized TA coefficients" future work):
// a zero in a context that is mostly zero costs ~0.01 bit. docs/decisions.md, "Entropy coding".

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace tamr {

/// The adaptive probability of a 0, in 1/4096. Adapts by 1/32 of the distance per symbol.
struct BitModel {
    std::uint16_t p = 2048;
};

class RangeEncoder {
public:
    /// Codes `bit` (0 or 1) with the probability of `model`, then adapts it.
    void encode(BitModel& model, unsigned bit);
    /// Codes the low `bits` bits of `value` (at most 24) at one bit each, most significant first.
    void encode_direct(std::uint32_t value, unsigned bits);
    /// Flushes and hands over the bytes; the encoder is empty afterwards.
    std::vector<unsigned char> finish();

private:
    void shift_low();
    std::uint64_t low_ = 0;
    std::uint32_t range_ = 0xFFFFFFFFu;
    unsigned char cache_ = 0;
    std::uint64_t pending_ = 1;  // bytes held back for a carry: the cache and pending 0xFF bytes
    std::vector<unsigned char> out_;
};

/// Decodes what RangeEncoder wrote. Never reads outside `bytes`: past its end it reads zeros and
/// remembers it, so a truncated stream is caught by `finished_exactly()`.
class RangeDecoder {
public:
    explicit RangeDecoder(std::span<const unsigned char> bytes);
    unsigned decode(BitModel& model);
    std::uint32_t decode_direct(unsigned bits);
    /// True when the decoder consumed exactly the encoder's bytes: neither fewer (garbage after
    /// the stream) nor more (a truncated stream).
    bool finished_exactly() const { return at_ == bytes_.size() && !overrun_; }
    /// True once the decoder has read past the end of its bytes, or its first byte was not 0.
    bool overran() const { return overrun_; }

private:
    unsigned char next() {
        if (at_ < bytes_.size()) return bytes_[at_++];
        overrun_ = true;
        return 0;
    }
    std::span<const unsigned char> bytes_;
    std::size_t at_ = 0;
    bool overrun_ = false;
    std::uint32_t range_ = 0xFFFFFFFFu;
    std::uint32_t code_ = 0;
};

/// The adaptive models of one integer context: a zero flag, the exponent of the magnitude in
/// unary (Elias-gamma style) and the first bit below the leading one; the other mantissa bits and
/// the sign are coded at one bit each.
struct IntegerModel {
    static constexpr unsigned kMaxExponent = 30;  ///< magnitudes below 2^31
    BitModel zero;
    std::array<BitModel, kMaxExponent + 1> exponent;
    std::array<BitModel, kMaxExponent + 1> mantissa;
};

/// Codes a signed integer with |v| < 2^31 in `model`.
void encode_integer(RangeEncoder& encoder, IntegerModel& model, std::int64_t value);
/// Decodes one; throws FormatError naming `what` once the stream has run out (or never was
/// one: a first byte other than the encoder's 0). No stream, however corrupt, loops longer
/// than kMaxExponent steps.
std::int32_t decode_integer(RangeDecoder& decoder, IntegerModel& model, const std::string& what);

}  // namespace tamr
