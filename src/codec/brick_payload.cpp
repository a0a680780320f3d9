#include "tamr/codec/brick_payload.hpp"

#include <zstd.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <string>

#include "tamr/codec/bit_packing.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"

namespace tamr {

static_assert(std::endian::native == std::endian::little, "payloads are little endian");

namespace {

constexpr char kMagic[4] = {'T', 'A', 'M', 'B'};
constexpr std::uint16_t kVersion = 1, kCodedVersion = 2;
// Coded payload: magic 4, version 2, kind 1, flags 1, dims u16 x 3, ranks u16 x 3, step 4,
// level 4, blocks 12, body size 4.
constexpr std::size_t kCodedHeaderSize = 4 + 2 + 1 + 1 + 6 + 6 + 4 + 4 + 12 + 4;
constexpr std::uint8_t kFlagHotCorner = 1, kFlagZstd = 2;
// Coded payload flags; its residual section after the body: step 4, box begin u16 x 3, box
// size u16 x 3, stream size 4, the stream.
constexpr std::uint8_t kCodedFlagResidual = 1, kCodedFlagResidual2 = 2;  // coded as ResidualCoding::v1 / v2
constexpr std::size_t kResidualHeaderSize = 4 + 6 + 6 + 4;
// magic 4, version 2, kind 1, flags 1, factor bits 1, core bits 1, core kind 1, order 1,
// dims 12, ranks 12, factor min/max 8, core a/b 8, hot corner 4, level 4, blocks 12,
// body size 4, raw body size 4.
constexpr std::size_t kHeaderSize = 4 + 2 + 1 + 1 + 1 + 1 + 1 + 1 + 12 + 12 + 8 + 8 + 4 + 4 + 12 + 4 + 4;

template <class V>
void put(std::vector<unsigned char>& out, V v) {
    const auto* p = reinterpret_cast<const unsigned char*>(&v);
    out.insert(out.end(), p, p + sizeof(V));
}

template <class V>
V get(const unsigned char* p) {
    V v;
    std::memcpy(&v, p, sizeof(V));
    return v;
}

std::size_t factor_bytes(const std::array<std::uint32_t, 3>& dims, const std::array<std::uint32_t, 3>& ranks,
                         unsigned bits) {
    std::size_t count = 0;
    for (std::size_t n = 0; n < 3; ++n) count += std::size_t(dims[n]) * ranks[n];
    return bits == 32 ? 4 * count : packed_size(count, bits);
}

std::size_t core_bytes(const std::array<std::uint32_t, 3>& ranks, unsigned bits) {
    const std::size_t count = std::size_t(ranks[0]) * ranks[1] * ranks[2];
    return bits == 32 ? 4 * count : packed_size(count, bits);
}

struct CoreCoding {
    LinearQuantizer linear;
    LogQuantizer log;
    float hot_corner = 0;
};

// Quantizes a core into `body`, returning the parameters (Sec. 5.2.1, Eq. 5.2).
CoreCoding code_core(const Tensor<float>& core, const QuantizationScheme& s, std::vector<unsigned char>& body) {
    CoreCoding c;
    const std::span<const float> all = core.values();
    if (s.core == CoreQuantization::float32) {
        const auto* p = reinterpret_cast<const unsigned char*>(all.data());
        body.insert(body.end(), p, p + all.size() * 4);
        return c;
    }
    // With the hot corner kept as float, the others set the range alone.
    const std::span<const float> ranged = s.hot_corner && !all.empty() ? all.subspan(1) : all;
    if (s.hot_corner && !all.empty()) c.hot_corner = all[0];
    std::vector<std::uint32_t> codes(all.size());
    if (s.core == CoreQuantization::linear) {
        c.linear = LinearQuantizer::fit(ranged, s.core_bits);
        for (std::size_t i = 0; i < all.size(); ++i) codes[i] = c.linear.quantize(all[i]);
    } else {
        c.log = s.core == CoreQuantization::log ? LogQuantizer::fit(ranged, s.core_bits)
                                                : LogQuantizer::fit_best_delta(ranged, s.core_bits);
        c.log.quantize_all(all, codes.data());
    }
    if (s.hot_corner && !codes.empty()) codes[0] = 0;
    pack_codes(codes, s.core_bits, body);
    return c;
}

std::vector<unsigned char> assemble(PayloadKind kind, const QuantizationScheme& s, const std::array<std::uint32_t, 3>& dims,
                                    const std::array<std::uint32_t, 3>& ranks, const LinearQuantizer& factor_q,
                                    const CoreCoding& core, const BaseReference& base, std::vector<unsigned char> body,
                                    const PayloadOptions& options) {
    std::uint8_t flags = s.hot_corner && s.core != CoreQuantization::float32 ? kFlagHotCorner : 0;
    const std::uint32_t raw_size = static_cast<std::uint32_t>(body.size());
    if (options.lossless && !body.empty()) {
        std::vector<unsigned char> packed(ZSTD_compressBound(body.size()));
        // With the frame checksum, a corrupt body is an error at decode, not garbage.
        ZSTD_CCtx* cctx = ZSTD_createCCtx();
        ZSTD_CCtx_setParameter(cctx, ZSTD_c_compressionLevel, options.zstd_level);
        ZSTD_CCtx_setParameter(cctx, ZSTD_c_checksumFlag, 1);
        const std::size_t n = ZSTD_compress2(cctx, packed.data(), packed.size(), body.data(), body.size());
        ZSTD_freeCCtx(cctx);
        if (!ZSTD_isError(n) && n < body.size()) {
            packed.resize(n);
            body = std::move(packed);
            flags |= kFlagZstd;
        }
    }
    std::vector<unsigned char> out;
    out.reserve(kHeaderSize + body.size());
    out.insert(out.end(), kMagic, kMagic + 4);
    put(out, kVersion);
    put(out, static_cast<std::uint8_t>(kind));
    put(out, flags);
    put(out, static_cast<std::uint8_t>(kind == PayloadKind::core_only ? 0 : s.factor_bits));
    put(out, static_cast<std::uint8_t>(s.core_bits));
    put(out, static_cast<std::uint8_t>(s.core));
    put(out, std::uint8_t{3});
    for (auto d : dims) put(out, d);
    for (auto r : ranks) put(out, r);
    put(out, factor_q.min);
    put(out, factor_q.max);
    if (s.core == CoreQuantization::linear) {
        put(out, core.linear.min);
        put(out, core.linear.max);
    } else {
        put(out, core.log.max_abs);
        put(out, core.log.delta);
    }
    put(out, core.hot_corner);
    put(out, base.level);
    for (auto b : base.blocks) put(out, b);
    put(out, static_cast<std::uint32_t>(body.size()));
    put(out, raw_size);
    out.insert(out.end(), body.begin(), body.end());
    return out;
}

std::array<std::uint32_t, 3> checked_u32(const Shape& s, const char* what) {
    if (s.order() != 3) throw InvalidArgument(std::string("brick payload: ") + what + " must have order 3");
    std::array<std::uint32_t, 3> v{};
    for (std::size_t n = 0; n < 3; ++n) {
        if (s[n] == 0 || s[n] > 65535)
            throw InvalidArgument(std::string("brick payload: ") + what + " " + s.to_string() + " outside [1, 65535]");
        v[n] = static_cast<std::uint32_t>(s[n]);
    }
    return v;
}

}  // namespace

std::vector<unsigned char> encode_brick(const TuckerModel<float>& model, const QuantizationScheme& s,
                                        const PayloadOptions& options) {
    model.validate();
    const auto dims = checked_u32(model.dims(), "dims");
    const auto ranks = checked_u32(model.ranks(), "ranks");
    std::vector<unsigned char> body;
    LinearQuantizer factor_q;
    factor_q.bits = s.factor_bits == 32 ? 16 : s.factor_bits;
    if (s.factor_bits == 32) {
        for (const auto& u : model.factors) {
            const auto* p = reinterpret_cast<const unsigned char*>(u.data());
            body.insert(body.end(), p, p + u.numel() * 4);
        }
    } else {
        // One min/max pair for all three matrices (Sec. 5.2.1).
        float lo = 0, hi = 0;
        bool first = true;
        for (const auto& u : model.factors)
            for (float v : u.values()) {
                lo = first ? v : std::min(lo, v);
                hi = first ? v : std::max(hi, v);
                first = false;
            }
        factor_q.min = lo;
        factor_q.max = hi;
        std::vector<std::uint32_t> codes;
        for (const auto& u : model.factors)
            for (float v : u.values()) codes.push_back(factor_q.quantize(v));
        pack_codes(codes, s.factor_bits, body);
    }
    const CoreCoding core = code_core(model.core, s, body);
    return assemble(PayloadKind::factors_and_core, s, dims, ranks, factor_q, core, {}, std::move(body), options);
}

std::vector<unsigned char> encode_core(const Tensor<float>& core, const std::array<std::uint32_t, 3>& brick_dims,
                                       const QuantizationScheme& s, const BaseReference& base,
                                       const PayloadOptions& options) {
    const auto ranks = checked_u32(core.shape(), "core ranks");
    for (auto d : brick_dims)
        if (d == 0 || d > 65535) throw InvalidArgument("brick payload: brick dims outside [1, 65535]");
    std::vector<unsigned char> body;
    const CoreCoding coding = code_core(core, s, body);
    return assemble(PayloadKind::core_only, s, brick_dims, ranks, LinearQuantizer{}, coding, base, std::move(body), options);
}

std::vector<unsigned char> encode_coded(const QuantizedTucker& q, float step, const std::array<std::uint32_t, 3>& brick_dims,
                                        const BaseReference& base) {
    if (!(step > 0) || !std::isfinite(step)) throw InvalidArgument("coded payload: step must be finite and > 0");
    for (std::size_t n = 0; n < 3; ++n) {
        if (brick_dims[n] == 0 || brick_dims[n] > 65535 || q.ranks[n] == 0 || q.ranks[n] > brick_dims[n])
            throw InvalidArgument("coded payload: dims or ranks outside [1, 65535] or ranks above dims");
        if (q.has_factors() && q.dims[n] != brick_dims[n]) throw InvalidArgument("coded payload: factor rows differ from the dims");
        if (q.factors[n].size() != (q.has_factors() ? std::size_t(q.dims[n]) * q.ranks[n] : 0) ||
            q.factor_exponents[n].size() != (q.has_factors() ? q.ranks[n] : 0))
            throw InvalidArgument("coded payload: factor codes do not fit the dims and ranks");
        for (const std::int32_t c : q.factors[n])
            if (std::llabs(c) > kMaxCoefficientCode) throw InvalidArgument("coded payload: a factor code above 2^30");
    }
    if (q.core.size() != q.core_size()) throw InvalidArgument("coded payload: core codes do not fit the ranks");
    for (const std::int32_t c : q.core)
        if (std::llabs(c) > kMaxCoefficientCode) throw InvalidArgument("coded payload: a core code above 2^30");
    const std::vector<unsigned char> body = encode_coefficients(q);
    std::vector<unsigned char> out;
    out.reserve(kCodedHeaderSize + body.size());
    out.insert(out.end(), kMagic, kMagic + 4);
    put(out, kCodedVersion);
    put(out, static_cast<std::uint8_t>(q.has_factors() ? PayloadKind::factors_and_core : PayloadKind::core_only));
    put(out, std::uint8_t{0});
    for (auto d : brick_dims) put(out, static_cast<std::uint16_t>(d));
    for (auto r : q.ranks) put(out, static_cast<std::uint16_t>(r));
    put(out, step);
    put(out, base.level);
    for (auto b : base.blocks) put(out, b);
    put(out, static_cast<std::uint32_t>(body.size()));
    out.insert(out.end(), body.begin(), body.end());
    return out;
}

void attach_residual(std::vector<unsigned char>& payload, float step, const ResidualBox& box, std::span<const unsigned char> stream,
                     ResidualCoding coding) {
    if (payload.size() < kCodedHeaderSize || std::memcmp(payload.data(), kMagic, 4) != 0 ||
        get<std::uint16_t>(payload.data() + 4) != kCodedVersion || payload[7] != 0 ||
        payload.size() != kCodedHeaderSize + get<std::uint32_t>(payload.data() + 40))
        throw InvalidArgument("attach_residual: not a coded payload without a residual");
    if (!(step > 0) || !std::isfinite(step)) throw InvalidArgument("attach_residual: step is not finite and positive");
    for (std::size_t n = 0; n < 3; ++n)
        if (box.size[n] == 0 || std::size_t(box.begin[n]) + box.size[n] > 65535)
            throw InvalidArgument("attach_residual: an empty box or one beyond 65535");
    if (stream.size() > 0xFFFFFFFFu) throw InvalidArgument("attach_residual: stream above 4 GiB");
    payload[7] |= coding == ResidualCoding::v1 ? kCodedFlagResidual : kCodedFlagResidual2;
    put(payload, step);
    for (auto b : box.begin) put(payload, static_cast<std::uint16_t>(b));
    for (auto n : box.size) put(payload, static_cast<std::uint16_t>(n));
    put(payload, static_cast<std::uint32_t>(stream.size()));
    payload.insert(payload.end(), stream.begin(), stream.end());
}

namespace {

// Version 2: the header's fields, checked, and the integer coefficients of shells below
// limits.shells.
QuantizedTucker read_coded(std::span<const unsigned char> bytes, const std::string& what, const PayloadLimits& limits, PayloadKind& kind,
                           std::array<std::uint32_t, 3>& dims, std::array<std::uint32_t, 3>& ranks, BaseReference& base, float& step,
                           ResidualSection& residual) {
    auto fail = [&](const std::string& why) -> void { throw FormatError(what + ": " + why); };
    if (bytes.size() < kCodedHeaderSize)
        fail("coded payload of " + std::to_string(bytes.size()) + " bytes is shorter than its header");
    const unsigned char* p = bytes.data();
    if (p[6] != 1 && p[6] != 2) fail("unknown payload kind " + std::to_string(p[6]));
    kind = static_cast<PayloadKind>(p[6]);
    if ((p[7] & ~(kCodedFlagResidual | kCodedFlagResidual2)) || p[7] == (kCodedFlagResidual | kCodedFlagResidual2))
        fail("unknown payload flags " + std::to_string(p[7]));
    for (std::size_t n = 0; n < 3; ++n) {
        dims[n] = get<std::uint16_t>(p + 8 + 2 * n);
        ranks[n] = get<std::uint16_t>(p + 14 + 2 * n);
        // Checked before anything is allocated for them.
        if (dims[n] == 0 || dims[n] > limits.max_edge)
            fail("dim " + std::to_string(dims[n]) + " outside [1, " + std::to_string(limits.max_edge) + "]");
        if (ranks[n] == 0 || ranks[n] > dims[n]) fail("rank " + std::to_string(ranks[n]) + " outside [1, dim " + std::to_string(dims[n]) + "]");
    }
    step = get<float>(p + 20);
    if (!(step > 0) || !std::isfinite(step)) fail("core step is not finite and positive");
    base.level = get<std::uint32_t>(p + 24);
    for (std::size_t n = 0; n < 3; ++n) base.blocks[n] = get<std::uint32_t>(p + 28 + 4 * n);
    const auto body_size = get<std::uint32_t>(p + 40);
    const std::size_t after = bytes.size() - kCodedHeaderSize;
    residual = {};
    if (p[7] != 0) {
        if (after < std::size_t(body_size) + kResidualHeaderSize)
            fail("payload of " + std::to_string(bytes.size()) + " bytes is shorter than its body and residual header");
        const unsigned char* r = p + kCodedHeaderSize + body_size;
        const float rstep = get<float>(r);
        if (!(rstep > 0) || !std::isfinite(rstep)) fail("residual step is not finite and positive");
        for (std::size_t n = 0; n < 3; ++n) {
            residual.box.begin[n] = get<std::uint16_t>(r + 4 + 2 * n);
            residual.box.size[n] = get<std::uint16_t>(r + 10 + 2 * n);
            // In the decoded cube's coordinates (model 2's edge blocks hold fewer rows than it).
            if (residual.box.size[n] == 0 || residual.box.begin[n] + residual.box.size[n] > limits.max_edge)
                fail("residual box leaves the brick");
        }
        const auto stream = get<std::uint32_t>(r + 16);
        if (after - body_size - kResidualHeaderSize != stream)
            fail("payload has " + std::to_string(after - body_size - kResidualHeaderSize) + " residual bytes, its header says " +
                 std::to_string(stream));
        residual.step = rstep;
        residual.coding = p[7] == kCodedFlagResidual ? ResidualCoding::v1 : ResidualCoding::v2;
        residual.bytes = bytes.subspan(kCodedHeaderSize + body_size + kResidualHeaderSize);
    } else if (after != body_size) {
        fail("payload has " + std::to_string(after) + " body bytes, its header says " + std::to_string(body_size));
    }
    QuantizedTucker q;
    q.ranks = ranks;
    if (kind == PayloadKind::factors_and_core) q.dims = dims;
    decode_coefficients(bytes.subspan(kCodedHeaderSize, body_size), q, limits.shells == 0 ? std::size_t(-1) : limits.shells, what);
    return q;
}

// Version 2: entropy-decodes into float factors and core laid out as "U:32 B:32" bodies are.
void parse_coded(std::span<const unsigned char> bytes, const std::string& what, const PayloadLimits& limits, PayloadKind& kind,
                 std::array<std::uint32_t, 3>& dims, std::array<std::uint32_t, 3>& ranks, BaseReference& base,
                 float& step, ResidualSection& residual, std::vector<unsigned char>& owned, std::size_t& core_offset) {
    const QuantizedTucker q = read_coded(bytes, what, limits, kind, dims, ranks, base, step, residual);
    // Dequantized straight into the "U:32 B:32" layout: factors column by column, then the core.
    std::size_t floats = q.core.size();
    for (const auto& u : q.factors) floats += u.size();
    owned.resize(4 * floats);
    unsigned char* out = owned.data();
    const auto put_float = [&out](float v) {
        std::memcpy(out, &v, 4);
        out += 4;
    };
    for (std::size_t n = 0; n < 3 && q.has_factors(); ++n)
        for (std::size_t c = 0; c < ranks[n]; ++c) {
            const float delta = factor_step(q.factor_exponents[n][c]);
            const std::int32_t* codes = q.factors[n].data() + std::size_t(dims[n]) * c;
            for (std::size_t row = 0; row < dims[n]; ++row) put_float(float(codes[row]) * delta);
        }
    core_offset = 4 * (floats - q.core.size());
    for (const std::int32_t c : q.core) put_float(float(c) * step);
}

}  // namespace

std::optional<CodedPayloadParts> coded_payload_parts(std::span<const unsigned char> bytes, const std::string& what) {
    // Anything not a coded payload goes through parse, which names what is wrong with it.
    if (bytes.size() < 6 || std::memcmp(bytes.data(), kMagic, 4) != 0 || get<std::uint16_t>(bytes.data() + 4) != kCodedVersion) {
        (void)BrickPayload::parse(bytes, what);
        return std::nullopt;
    }
    PayloadKind kind{};
    std::array<std::uint32_t, 3> dims{}, ranks{};
    BaseReference base;
    float step = 0;
    ResidualSection residual;
    const QuantizedTucker q = read_coded(bytes, what, {}, kind, dims, ranks, base, step, residual);
    CodedPayloadParts parts;
    parts.header_bytes = kCodedHeaderSize;
    parts.residual_bytes = residual.step > 0 ? kResidualHeaderSize + residual.bytes.size() : 0;
    parts.body_bytes = bytes.size() - kCodedHeaderSize - parts.residual_bytes;
    parts.bits = coded_bits(q);
    return parts;
}

BrickPayload BrickPayload::parse(std::span<const unsigned char> bytes, const std::string& what, const PayloadLimits& limits) {
    auto fail = [&](const std::string& why) -> void { throw FormatError(what + ": " + why); };
    if (bytes.size() < 6) fail("payload of " + std::to_string(bytes.size()) + " bytes has no header");
    const unsigned char* p = bytes.data();
    if (std::memcmp(p, kMagic, 4) != 0) fail("bad payload magic");
    const auto version = get<std::uint16_t>(p + 4);
    BrickPayload b;
    if (version != kCodedVersion && bytes.size() < kHeaderSize)
        fail("payload of " + std::to_string(bytes.size()) + " bytes is shorter than its " + std::to_string(kHeaderSize) +
             "-byte header");
    if (version == kCodedVersion) {
        parse_coded(bytes, what, limits, b.kind_, b.dims_, b.ranks_, b.base_, b.step_, b.residual_, b.owned_, b.core_offset_);
        b.coded_ = true;
        b.scheme_ = QuantizationScheme{32, 32, CoreQuantization::float32, false};
        b.body_size_ = b.owned_.size();
        return b;
    }
    if (version != kVersion) fail("payload version " + std::to_string(version) + ", this tamr reads versions 1 and 2");
    const auto kind = p[6];
    if (kind != 1 && kind != 2) fail("unknown payload kind " + std::to_string(kind));
    b.kind_ = static_cast<PayloadKind>(kind);
    const auto flags = p[7];
    if (flags & ~(kFlagHotCorner | kFlagZstd)) fail("unknown payload flags " + std::to_string(flags));
    const unsigned factor_bits = p[8], core_bits = p[9], core_kind = p[10], order = p[11];
    if (order != 3) fail("payload order " + std::to_string(order) + ", expected 3");
    if (b.kind_ == PayloadKind::factors_and_core && factor_bits != 8 && factor_bits != 16 && factor_bits != 32)
        fail("factor bits " + std::to_string(factor_bits) + " not 8, 16 or 32");
    if (b.kind_ == PayloadKind::core_only && factor_bits != 0) fail("a core-only payload with factor bits");
    if (core_kind > 3) fail("unknown core quantization " + std::to_string(core_kind));
    b.scheme_.core = static_cast<CoreQuantization>(core_kind);
    if (b.scheme_.core == CoreQuantization::float32 ? core_bits != 32 : (core_bits != 8 && core_bits != 12 && core_bits != 16))
        fail("core bits " + std::to_string(core_bits) + " do not fit the core quantization");
    b.scheme_.factor_bits = factor_bits ? factor_bits : 16;
    b.scheme_.core_bits = core_bits;
    b.scheme_.hot_corner = (flags & kFlagHotCorner) != 0;
    if (b.scheme_.hot_corner && b.scheme_.core == CoreQuantization::float32) fail("hot corner flag on a float core");
    b.lossless_ = (flags & kFlagZstd) != 0;
    std::size_t at = 12;
    for (auto& d : b.dims_) d = get<std::uint32_t>(p + at), at += 4;
    for (auto& r : b.ranks_) r = get<std::uint32_t>(p + at), at += 4;
    for (std::size_t n = 0; n < 3; ++n) {
        if (b.dims_[n] == 0 || b.dims_[n] > limits.max_edge)
            fail("dim " + std::to_string(b.dims_[n]) + " outside [1, " + std::to_string(limits.max_edge) + "]");
        if (b.ranks_[n] == 0 || b.ranks_[n] > limits.max_edge)
            fail("rank " + std::to_string(b.ranks_[n]) + " outside [1, " + std::to_string(limits.max_edge) + "]");
        if (b.kind_ == PayloadKind::factors_and_core && b.ranks_[n] > b.dims_[n])
            fail("rank " + std::to_string(b.ranks_[n]) + " above dim " + std::to_string(b.dims_[n]));
    }
    b.factor_q_.min = get<float>(p + at);
    b.factor_q_.max = get<float>(p + at + 4);
    b.factor_q_.bits = b.scheme_.factor_bits == 32 ? 16 : b.scheme_.factor_bits;
    const float core_a = get<float>(p + at + 8), core_b = get<float>(p + at + 12);
    b.hot_corner_ = get<float>(p + at + 16);
    at += 20;
    if (!std::isfinite(b.factor_q_.min) || !std::isfinite(b.factor_q_.max) || b.factor_q_.min > b.factor_q_.max)
        fail("factor range is not finite and ordered");
    if (!std::isfinite(core_a) || !std::isfinite(core_b) || !std::isfinite(b.hot_corner_)) fail("core parameters are not finite");
    if (b.scheme_.core == CoreQuantization::linear) {
        if (core_a > core_b) fail("core range is not ordered");
        b.core_linear_ = {core_a, core_b, core_bits};
    } else if (b.scheme_.core != CoreQuantization::float32) {
        if (core_a < 0 || !(core_b > 0)) fail("core |x|max below 0 or scale not positive");
        b.core_log_ = {core_a, core_b, core_bits};
    }
    b.base_.level = get<std::uint32_t>(p + at);
    for (std::size_t n = 0; n < 3; ++n) b.base_.blocks[n] = get<std::uint32_t>(p + at + 4 + 4 * n);
    at += 16;
    const auto body_size = get<std::uint32_t>(p + at), raw_size = get<std::uint32_t>(p + at + 4);
    at += 8;
    const std::size_t expected_factors =
        b.kind_ == PayloadKind::factors_and_core ? factor_bytes(b.dims_, b.ranks_, b.scheme_.factor_bits) : 0;
    const std::size_t expected = expected_factors + core_bytes(b.ranks_, core_bits);
    if (raw_size != expected)
        fail("body of " + std::to_string(raw_size) + " bytes, dims and ranks need " + std::to_string(expected));
    if (bytes.size() - at != body_size)
        fail("payload has " + std::to_string(bytes.size() - at) + " body bytes, its header says " + std::to_string(body_size));
    if (b.lossless_) {
        const unsigned long long content = ZSTD_getFrameContentSize(p + at, body_size);
        if (content != raw_size) fail("zstd frame does not hold the " + std::to_string(raw_size) + " body bytes");
        b.owned_.resize(raw_size);
        const std::size_t n = ZSTD_decompress(b.owned_.data(), raw_size, p + at, body_size);
        if (ZSTD_isError(n) || n != raw_size) fail("corrupt zstd body");
    } else {
        if (body_size != raw_size) fail("uncompressed body size differs from its raw size");
        b.external_ = p + at;
    }
    b.core_offset_ = expected_factors;
    b.body_size_ = raw_size;
    if (core_bits <= 12 && b.scheme_.core != CoreQuantization::float32) {
        b.core_table_.resize(std::size_t{1} << core_bits);
        for (std::uint32_t c = 0; c < b.core_table_.size(); ++c)
            b.core_table_[c] = b.scheme_.core == CoreQuantization::linear ? b.core_linear_.dequantize(c) : b.core_log_.dequantize(c);
    }
    return b;
}

float BrickPayload::core_value(std::uint32_t code) const {
    if (!core_table_.empty()) return core_table_[code];
    return scheme_.core == CoreQuantization::linear ? core_linear_.dequantize(code) : core_log_.dequantize(code);
}

void BrickPayload::factor(std::size_t mode, std::size_t columns, float* out) const {
    if (kind_ != PayloadKind::factors_and_core) throw InvalidArgument("brick payload: a core-only payload has no factors");
    if (mode >= 3 || columns > ranks_[mode]) throw InvalidArgument("brick payload: factor request outside the ranks");
    std::size_t first = 0;  // code index of the mode's first coefficient
    for (std::size_t n = 0; n < mode; ++n) first += std::size_t(dims_[n]) * ranks_[n];
    const std::size_t count = std::size_t(dims_[mode]) * columns;
    const unsigned char* data = body();
    if (scheme_.factor_bits == 32) {
        std::memcpy(out, data + 4 * first, 4 * count);
        return;
    }
    const float lo = factor_q_.min;
    const float step = static_cast<float>(factor_q_.step());
    for (std::size_t i = 0; i < count; ++i) out[i] = lo + step * static_cast<float>(unpack_code(data, first + i, scheme_.factor_bits));
}

void BrickPayload::core(const std::array<std::size_t, 3>& k, float* out) const {
    for (std::size_t n = 0; n < 3; ++n)
        if (k[n] < 1 || k[n] > ranks_[n]) throw InvalidArgument("brick payload: core block outside the ranks");
    const unsigned char* data = body() + core_offset_;
    std::size_t o = 0;
    for (std::size_t z = 0; z < k[2]; ++z)
        for (std::size_t y = 0; y < k[1]; ++y) {
            const std::size_t row = std::size_t(ranks_[0]) * (y + std::size_t(ranks_[1]) * z);
            if (scheme_.core == CoreQuantization::float32) {
                std::memcpy(out + o, data + 4 * row, 4 * k[0]);
                o += k[0];
                continue;
            }
            for (std::size_t x = 0; x < k[0]; ++x) out[o++] = core_value(unpack_code(data, row + x, scheme_.core_bits));
        }
    if (scheme_.hot_corner) out[0] = hot_corner_;
}

TuckerModel<float> BrickPayload::model() const {
    TuckerModel<float> m;
    m.core = Tensor<float>(Shape{ranks_[0], ranks_[1], ranks_[2]}, uninitialized);
    core({ranks_[0], ranks_[1], ranks_[2]}, m.core.data());
    if (kind_ == PayloadKind::factors_and_core)
        for (std::size_t n = 0; n < 3; ++n) {
            m.factors.emplace_back(Shape{dims_[n], ranks_[n]}, uninitialized);
            factor(n, ranks_[n], m.factors.back().data());
        }
    return m;
}

}  // namespace tamr
