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

/// A BitModel that adapts fast while it is young: by 1/4 of the distance for its first 6
/// decisions, then 1/8, 1/16 and from the 19th on BitModel's 1/32 (docs/decisions.md, "Residual
/// contexts"). For contexts that see few decisions per stream, where the fixed rate is slow to
/// leave the first guess.
struct FastStartBitModel {
    std::uint16_t p = 2048;
    std::uint8_t seen = 0;  ///< decisions coded, up to 18
};

namespace detail {
inline unsigned adapt_shift(const BitModel&) { return 5; }  // RangeDecoder::kAdaptShift (asserted below it)
inline unsigned adapt_shift(const FastStartBitModel& m) {
    constexpr std::uint8_t kShifts[19] = {2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3, 4, 4, 4, 4, 4, 4, 5};  // 2 + seen / 6
    return kShifts[m.seen];
}
inline void note_decision(BitModel&) {}
inline void note_decision(FastStartBitModel& m) { m.seen = static_cast<std::uint8_t>(m.seen + (m.seen < 18 ? 1 : 0)); }
/// Moves `model` toward the bit it just coded: the same arithmetic in every encoder and decoder.
template <class Model>
void adapt(Model& model, unsigned bit, std::uint32_t one) {
    const unsigned shift = adapt_shift(model);
    if (bit == 0)
        model.p = static_cast<std::uint16_t>(model.p + ((one - model.p) >> shift));
    else
        model.p = static_cast<std::uint16_t>(model.p - (model.p >> shift));
    note_decision(model);
}
}  // namespace detail

class RangeEncoder {
public:
    /// Codes `bit` (0 or 1) with the probability of `model`, then adapts it.
    void encode(BitModel& model, unsigned bit);
    void encode(FastStartBitModel& model, unsigned bit);
    /// Codes the low `bits` bits of `value` (at most 16) as one equiprobable symbol.
    void encode_direct(std::uint32_t value, unsigned bits);
    /// Flushes and hands over the bytes; the encoder is empty afterwards.
    std::vector<unsigned char> finish();

private:
    template <class Model>
    void encode_with(Model& model, unsigned bit);
    void shift_low();
    std::uint64_t low_ = 0;
    std::uint32_t range_ = 0xFFFFFFFFu;
    unsigned char cache_ = 0;
    std::uint64_t pending_ = 1;  // bytes held back for a carry: the cache and pending 0xFF bytes
    std::vector<unsigned char> out_;
};

/// RangeEncoder's interface without output: adds up what each decision would cost,
/// -log2 of its probability (a direct bit: 1), into the bucket chosen by `into()`, adapting the
/// models exactly as the encoder does. Used to say where a stream's bits go.
class BitCounter {
public:
    static constexpr std::size_t kBuckets = 4;
    void into(std::size_t bucket) { bucket_ = bucket < kBuckets ? bucket : kBuckets - 1; }
    void encode(BitModel& model, unsigned bit);
    void encode(FastStartBitModel& model, unsigned bit);
    void encode_direct(std::uint32_t, unsigned bits) { bits_[bucket_] += double(bits); }
    const std::array<double, kBuckets>& bits() const { return bits_; }

private:
    template <class Model>
    void encode_with(Model& model, unsigned bit);
    std::array<double, kBuckets> bits_{};
    std::size_t bucket_ = 0;
};

/// RangeEncoder's interface that only adapts the models, as the encoder would: for a search
/// that reads the models' costs itself and needs them where the stream would leave them.
class ModelAdapter {
public:
    void encode(BitModel& model, unsigned bit) { detail::adapt(model, bit, 1u << 12); }
    void encode(FastStartBitModel& model, unsigned bit) { detail::adapt(model, bit, 1u << 12); }
    void encode_direct(std::uint32_t, unsigned) {}
};

/// Decodes what RangeEncoder wrote. Never reads outside `bytes`: past its end it reads zeros and
/// remembers it, so a truncated stream is caught by `finished_exactly()`.
class RangeDecoder {
public:
    explicit RangeDecoder(std::span<const unsigned char> bytes);
    /// Inline: the decoders' inner loop runs one of these per coded bit.
    template <class Model>
    unsigned decode(Model& model) {
        const std::uint32_t bound = (range_ >> kProbabilityBits) * model.p;
        unsigned bit;
        if (code_ < bound) {
            range_ = bound;
            bit = 0;
        } else {
            code_ -= bound;
            range_ -= bound;
            bit = 1;
        }
        detail::adapt(model, bit, kProbabilityOne);
        normalize();
        return bit;
    }
    /// `bits` (at most 16) equiprobable bits at once, most significant first.
    std::uint32_t decode_direct(unsigned bits) {
        range_ >>= bits;
        std::uint32_t value = code_ / range_;
        // A corrupt stream can point past the last value: clamp, the exactness check catches it.
        if (value >> bits) value = (1u << bits) - 1, overrun_ = true;
        code_ -= value * range_;
        normalize();
        return value;
    }
    /// decode_direct(1) without its division (a sign costs one compare): the same arithmetic,
    /// since value = code / (range >> 1) is 0 or 1 unless the stream is corrupt.
    unsigned decode_direct_bit() {
        range_ >>= 1;
        const unsigned bit = code_ >= range_ ? 1u : 0u;
        if (code_ - (bit ? range_ : 0u) >= range_) overrun_ = true;  // value 2: corrupt, as decode_direct clamps it
        code_ -= bit ? range_ : 0u;
        normalize();
        return bit;
    }
    /// True when the decoder consumed exactly the encoder's bytes: neither fewer (garbage after
    /// the stream) nor more (a truncated stream).
    bool finished_exactly() const { return at_ == bytes_.size() && !overrun_; }
    /// True once the decoder has read past the end of its bytes, or its first byte was not 0.
    bool overran() const { return overrun_; }

    static constexpr unsigned kProbabilityBits = 12, kAdaptShift = 5;
    static constexpr std::uint32_t kProbabilityOne = 1u << kProbabilityBits, kTop = 1u << 24;
    static_assert(kAdaptShift == 5, "detail::adapt_shift(BitModel) holds the same rate");

private:
    void normalize() {
        while (range_ < kTop) {
            range_ <<= 8;
            code_ = (code_ << 8) | next();
        }
    }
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
/// unary (Elias-gamma style) and the first bit below the leading one; the other mantissa bits
/// go as equiprobable symbols of at most 16 bits (most significant chunk first), the sign as one
/// equiprobable bit.
template <class Bit>
struct BasicIntegerModel {
    static constexpr unsigned kMaxExponent = 30;  ///< magnitudes below 2^31
    Bit zero;
    std::array<Bit, kMaxExponent + 1> exponent;
    std::array<Bit, kMaxExponent + 1> mantissa;
};
using IntegerModel = BasicIntegerModel<BitModel>;
/// The integer models of contexts that see few numbers per stream (residual codes).
using FastStartIntegerModel = BasicIntegerModel<FastStartBitModel>;

/// Codes a signed integer with |v| < 2^31 in `model` (Encoder: RangeEncoder, or BitCounter
/// to count what it would cost).
template <class Encoder, class Bit>
void encode_integer(Encoder& encoder, BasicIntegerModel<Bit>& model, std::int64_t value);
/// encode_integer without the sign: a magnitude below 2^31.
template <class Encoder, class Bit>
void encode_magnitude(Encoder& encoder, BasicIntegerModel<Bit>& model, std::uint64_t magnitude);

/// Throws FormatError "<what>: coded stream ends early" (out of line: keeps decode_integer small).
[[noreturn]] void throw_stream_ended(const std::string& what);

/// What follows a zero flag of 1 in encode_magnitude's code: a magnitude of at least 1; throws
/// as decode_integer.
template <class Bit>
std::uint32_t decode_nonzero_magnitude(RangeDecoder& decoder, BasicIntegerModel<Bit>& model, const std::string& what) {
    unsigned exponent = 0;
    // The unary exponent stops at kMaxExponent, so no stream, however corrupt, loops longer.
    while (exponent < IntegerModel::kMaxExponent && decoder.decode(model.exponent[exponent])) ++exponent;
    if (decoder.overran()) throw_stream_ended(what);
    std::uint32_t magnitude = 1;
    if (exponent > 0) {
        magnitude = (magnitude << 1) | decoder.decode(model.mantissa[exponent]);
        for (unsigned rest = exponent - 1; rest > 0;) {
            const unsigned chunk = rest > 16 ? 16 : rest;
            rest -= chunk;
            magnitude = (magnitude << chunk) | decoder.decode_direct(chunk);
        }
    }
    return magnitude;
}

/// Decodes what encode_magnitude wrote; throws as decode_integer.
template <class Bit>
std::uint32_t decode_magnitude(RangeDecoder& decoder, BasicIntegerModel<Bit>& model, const std::string& what) {
    if (decoder.decode(model.zero) == 0) return 0;
    return decode_nonzero_magnitude(decoder, model, what);
}

/// What follows a zero flag of 1 in encode_integer's code: the magnitude and the sign.
template <class Bit>
std::int32_t decode_nonzero_integer(RangeDecoder& decoder, BasicIntegerModel<Bit>& model, const std::string& what) {
    const auto m = static_cast<std::int64_t>(decode_nonzero_magnitude(decoder, model, what));
    return static_cast<std::int32_t>(decoder.decode_direct_bit() != 0 ? -m : m);
}

/// Decodes one; throws FormatError naming `what` once the stream has run out (or never was
/// one: a first byte other than the encoder's 0). No stream, however corrupt, loops longer
/// than kMaxExponent steps.
template <class Bit>
std::int32_t decode_integer(RangeDecoder& decoder, BasicIntegerModel<Bit>& model, const std::string& what) {
    const std::uint32_t magnitude = decode_magnitude(decoder, model, what);
    if (magnitude == 0) return 0;
    const bool negative = decoder.decode_direct_bit() != 0;
    const auto m = static_cast<std::int64_t>(magnitude);
    return static_cast<std::int32_t>(negative ? -m : m);
}

}  // namespace tamr
