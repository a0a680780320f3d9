#include "tamr/codec/range_coder.hpp"

#include <cassert>
#include <cstdlib>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {
constexpr unsigned kProbabilityBits = 12;
constexpr std::uint32_t kOne = 1u << kProbabilityBits;
constexpr unsigned kAdaptShift = 5;
constexpr std::uint32_t kTop = 1u << 24;
}  // namespace

void RangeEncoder::shift_low() {
    // A byte leaves only when no carry can reach it any more: low below 0xFF000000 or a carry
    // already out (then it goes into the held-back bytes).
    if (static_cast<std::uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
        const auto carry = static_cast<unsigned char>(low_ >> 32);
        unsigned char held = cache_;
        do {
            out_.push_back(static_cast<unsigned char>(held + carry));
            held = 0xFF;
        } while (--pending_ != 0);
        cache_ = static_cast<unsigned char>(low_ >> 24);
    }
    ++pending_;
    low_ = (low_ & 0x00FFFFFFu) << 8;
}

void RangeEncoder::encode(BitModel& model, unsigned bit) {
    const std::uint32_t bound = (range_ >> kProbabilityBits) * model.p;
    if (bit == 0) {
        range_ = bound;
        model.p = static_cast<std::uint16_t>(model.p + ((kOne - model.p) >> kAdaptShift));
    } else {
        low_ += bound;
        range_ -= bound;
        model.p = static_cast<std::uint16_t>(model.p - (model.p >> kAdaptShift));
    }
    while (range_ < kTop) {
        range_ <<= 8;
        shift_low();
    }
}

void RangeEncoder::encode_direct(std::uint32_t value, unsigned bits) {
    assert(bits <= 24);
    for (unsigned b = bits; b-- > 0;) {
        range_ >>= 1;
        if ((value >> b) & 1u) low_ += range_;
        while (range_ < kTop) {
            range_ <<= 8;
            shift_low();
        }
    }
}

std::vector<unsigned char> RangeEncoder::finish() {
    for (int i = 0; i < 5; ++i) shift_low();
    std::vector<unsigned char> out = std::move(out_);
    *this = RangeEncoder();
    return out;
}

RangeDecoder::RangeDecoder(std::span<const unsigned char> bytes) : bytes_(bytes) {
    // The encoder's first byte is always 0 (the empty cache): anything else is not its stream.
    if (next() != 0) overrun_ = true;
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | next();
}

unsigned RangeDecoder::decode(BitModel& model) {
    const std::uint32_t bound = (range_ >> kProbabilityBits) * model.p;
    unsigned bit;
    if (code_ < bound) {
        range_ = bound;
        model.p = static_cast<std::uint16_t>(model.p + ((kOne - model.p) >> kAdaptShift));
        bit = 0;
    } else {
        code_ -= bound;
        range_ -= bound;
        model.p = static_cast<std::uint16_t>(model.p - (model.p >> kAdaptShift));
        bit = 1;
    }
    while (range_ < kTop) {
        range_ <<= 8;
        code_ = (code_ << 8) | next();
    }
    return bit;
}

std::uint32_t RangeDecoder::decode_direct(unsigned bits) {
    std::uint32_t value = 0;
    for (unsigned b = 0; b < bits; ++b) {
        range_ >>= 1;
        unsigned bit = 0;
        if (code_ >= range_) code_ -= range_, bit = 1;
        value = (value << 1) | bit;
        while (range_ < kTop) {
            range_ <<= 8;
            code_ = (code_ << 8) | next();
        }
    }
    return value;
}

void encode_integer(RangeEncoder& encoder, IntegerModel& model, std::int64_t value) {
    const std::uint64_t magnitude = static_cast<std::uint64_t>(value < 0 ? -value : value);
    assert(magnitude < (std::uint64_t{1} << (IntegerModel::kMaxExponent + 1)));
    encoder.encode(model.zero, magnitude != 0);
    if (magnitude == 0) return;
    const unsigned exponent = 63u - static_cast<unsigned>(__builtin_clzll(magnitude));
    for (unsigned b = 0; b < exponent; ++b) encoder.encode(model.exponent[b], 1);
    if (exponent < IntegerModel::kMaxExponent) encoder.encode(model.exponent[exponent], 0);
    if (exponent > 0) {
        encoder.encode(model.mantissa[exponent], (magnitude >> (exponent - 1)) & 1u);
        for (unsigned rest = exponent - 1; rest > 0;) {
            const unsigned chunk = rest > 24 ? 24 : rest;
            rest -= chunk;
            encoder.encode_direct(static_cast<std::uint32_t>(magnitude >> rest) & ((1u << chunk) - 1), chunk);
        }
    }
    encoder.encode_direct(value < 0 ? 1u : 0u, 1);
}

std::int32_t decode_integer(RangeDecoder& decoder, IntegerModel& model, const std::string& what) {
    if (decoder.decode(model.zero) == 0) return 0;
    unsigned exponent = 0;
    // The unary exponent stops at kMaxExponent, so no stream, however corrupt, loops longer.
    while (exponent < IntegerModel::kMaxExponent && decoder.decode(model.exponent[exponent])) ++exponent;
    if (decoder.overran()) throw FormatError(what + ": coded stream ends early");
    std::uint64_t magnitude = 1;
    if (exponent > 0) {
        magnitude = (magnitude << 1) | decoder.decode(model.mantissa[exponent]);
        for (unsigned rest = exponent - 1; rest > 0;) {
            const unsigned chunk = rest > 24 ? 24 : rest;
            rest -= chunk;
            magnitude = (magnitude << chunk) | decoder.decode_direct(chunk);
        }
    }
    const bool negative = decoder.decode_direct(1) != 0;
    const auto m = static_cast<std::int64_t>(magnitude);
    return static_cast<std::int32_t>(negative ? -m : m);
}

}  // namespace tamr
