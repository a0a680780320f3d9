#include "tamr/codec/range_coder.hpp"

#include <cassert>
#include <cmath>
#include <cstdlib>

#include "tamr/core/error.hpp"

namespace tamr {

namespace {
constexpr unsigned kProbabilityBits = RangeDecoder::kProbabilityBits;
constexpr std::uint32_t kOne = RangeDecoder::kProbabilityOne;
constexpr std::uint32_t kTop = RangeDecoder::kTop;
static_assert(kOne == 1u << 12, "ModelAdapter adapts with the same probability scale");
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

template <class Model>
void RangeEncoder::encode_with(Model& model, unsigned bit) {
    const std::uint32_t bound = (range_ >> kProbabilityBits) * model.p;
    if (bit == 0) {
        range_ = bound;
    } else {
        low_ += bound;
        range_ -= bound;
    }
    detail::adapt(model, bit, kOne);
    while (range_ < kTop) {
        range_ <<= 8;
        shift_low();
    }
}

void RangeEncoder::encode(BitModel& model, unsigned bit) { encode_with(model, bit); }
void RangeEncoder::encode(FastStartBitModel& model, unsigned bit) { encode_with(model, bit); }

void RangeEncoder::encode_direct(std::uint32_t value, unsigned bits) {
    assert(bits <= 16 && (value >> bits) == 0);
    range_ >>= bits;
    low_ += std::uint64_t(value) * range_;
    while (range_ < kTop) {
        range_ <<= 8;
        shift_low();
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

template <class Model>
void BitCounter::encode_with(Model& model, unsigned bit) {
    // The encoder's arithmetic: the probability of a 0 is p / 4096, adapted as the coder does.
    const double p0 = double(model.p) / double(RangeDecoder::kProbabilityOne);
    bits_[bucket_] -= std::log2(bit ? 1.0 - p0 : p0);
    detail::adapt(model, bit, RangeDecoder::kProbabilityOne);
}

void BitCounter::encode(BitModel& model, unsigned bit) { encode_with(model, bit); }
void BitCounter::encode(FastStartBitModel& model, unsigned bit) { encode_with(model, bit); }

template <class Encoder, class Bit>
void encode_magnitude(Encoder& encoder, BasicIntegerModel<Bit>& model, std::uint64_t magnitude) {
    assert(magnitude < (std::uint64_t{1} << (BasicIntegerModel<Bit>::kMaxExponent + 1)));
    encoder.encode(model.zero, magnitude != 0);
    if (magnitude == 0) return;
    const unsigned exponent = 63u - static_cast<unsigned>(__builtin_clzll(magnitude));
    for (unsigned b = 0; b < exponent; ++b) encoder.encode(model.exponent[b], 1);
    if (exponent < BasicIntegerModel<Bit>::kMaxExponent) encoder.encode(model.exponent[exponent], 0);
    if (exponent > 0) {
        encoder.encode(model.mantissa[exponent], (magnitude >> (exponent - 1)) & 1u);
        for (unsigned rest = exponent - 1; rest > 0;) {
            const unsigned chunk = rest > 16 ? 16 : rest;
            rest -= chunk;
            encoder.encode_direct(static_cast<std::uint32_t>(magnitude >> rest) & ((1u << chunk) - 1), chunk);
        }
    }
}

template <class Encoder, class Bit>
void encode_integer(Encoder& encoder, BasicIntegerModel<Bit>& model, std::int64_t value) {
    const std::uint64_t magnitude = static_cast<std::uint64_t>(value < 0 ? -value : value);
    encode_magnitude(encoder, model, magnitude);
    if (magnitude != 0) encoder.encode_direct(value < 0 ? 1u : 0u, 1);
}

template void encode_integer(RangeEncoder&, IntegerModel&, std::int64_t);
template void encode_integer(BitCounter&, IntegerModel&, std::int64_t);
template void encode_integer(ModelAdapter&, IntegerModel&, std::int64_t);
template void encode_magnitude(RangeEncoder&, FastStartIntegerModel&, std::uint64_t);
template void encode_magnitude(BitCounter&, FastStartIntegerModel&, std::uint64_t);

void throw_stream_ended(const std::string& what) { throw FormatError(what + ": coded stream ends early"); }

}  // namespace tamr
