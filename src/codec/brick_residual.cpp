// Built with -ffp-contract=off (src/CMakeLists.txt): residual_base's sums must not fuse.
#include "tamr/codec/brick_residual.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>

#include "tamr/codec/brick_payload.hpp"
#include "tamr/codec/coefficient_coder.hpp"
#include "tamr/codec/range_coder.hpp"
#include "tamr/core/error.hpp"

namespace tamr {

bool residual_supports(DType type) {
    return type == DType::u8 || type == DType::i8 || type == DType::u16 || type == DType::i16 || type == DType::f32;
}

float residual_step(double max_error, DType type, double magnitude) {
    if (!residual_supports(type))
        throw InvalidArgument(std::string("a residual bounds u8, i8, u16, i16 and f32 volumes, not ") + std::string(dtype_name(type)) +
                              " (a float does not hold every sample of it exactly)");
    if (!(max_error >= 0) || !std::isfinite(max_error)) throw InvalidArgument("max error must be finite and >= 0");
    if (dtype_is_float(type)) {
        if (max_error == 0) throw InvalidArgument("max error 0 (lossless) is for integer volumes; f32 needs a bound > 0");
        // A code leaves at most half the step; rounding the decoded sum to float adds at most half
        // a float spacing at `magnitude`. Two spacings under 2E (and E·2^-12, for round-off)
        // keep the sum within E.
        const float m = float(std::min(std::abs(magnitude), 3e38));
        const double spacing = double(std::nextafter(m, std::numeric_limits<float>::infinity())) - double(m);
        const double step = 2 * max_error * (1 - 1.0 / 4096) - 2 * spacing;
        if (!(step > 0))
            throw InvalidArgument("max error " + std::to_string(max_error) + " is below the float resolution of values around " +
                                  std::to_string(magnitude));
        float f = float(step);
        if (double(f) > step) f = std::nextafter(f, 0.f);
        return f;
    }
    return float(2 * std::floor(std::min(max_error, 65535.0)) + 1);
}

void residual_base(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const ResidualBox& box,
                   const BrickFloor& floor, DType type, std::vector<float>& base) {
    const auto& ranks = payload.ranks();
    const auto& dims = payload.dims();
    const bool own = payload.kind() == PayloadKind::factors_and_core;
    if (!own && factors.size() != 3) throw InvalidArgument("residual_base: a model-2 core needs its three bases");
    // The box's rows of each factor, m_n x K_n column-major.
    std::array<std::vector<float>, 3> u;
    std::vector<float> column;
    for (std::size_t n = 0; n < 3; ++n) {
        const std::size_t m = box.size[n], k = ranks[n], first = box.begin[n];
        // The box is in the decoded cube's rows: model 1's factor rows, model 2's base rows.
        if (first + m > (own ? dims[n] : factors[n].dim(0))) throw InvalidArgument("residual_base: the box leaves the brick");
        u[n].resize(m * k);
        if (own) {
            column.resize(std::size_t(dims[n]) * k);
            payload.factor(n, k, column.data());
            for (std::size_t c = 0; c < k; ++c)
                std::copy_n(column.data() + first + dims[n] * c, m, u[n].data() + m * c);
        } else {
            const TensorView<const float>& f = factors[n];
            if (f.dim(1) < k) throw InvalidArgument("residual_base: a base does not fit the core");
            for (std::size_t c = 0; c < k; ++c)
                for (std::size_t r = 0; r < m; ++r) u[n][r + m * c] = f(first + r, c);
        }
    }
    const std::size_t k0 = ranks[0], k1 = ranks[1], k2 = ranks[2], m0 = box.size[0], m1 = box.size[1], m2 = box.size[2];
    std::vector<float> core(k0 * k1 * k2);
    payload.core({k0, k1, k2}, core.data());
    // Three mode products, each output a sum in index order (t = t + a·b, never fused): the
    // inner loops run over contiguous outputs, so vectorizing them does not reorder any sum.
    std::vector<float> first(m0 * k1 * k2, 0.f), second(m0 * m1 * k2, 0.f);
    for (std::size_t bc = 0; bc < k1 * k2; ++bc)
        for (std::size_t a = 0; a < k0; ++a) {
            const float c = core[a + k0 * bc];
            const float* col = u[0].data() + m0 * a;
            float* t = first.data() + m0 * bc;
            for (std::size_t i = 0; i < m0; ++i) t[i] = t[i] + c * col[i];
        }
    for (std::size_t c = 0; c < k2; ++c)
        for (std::size_t y = 0; y < m1; ++y)
            for (std::size_t b = 0; b < k1; ++b) {
                const float w = u[1][y + m1 * b];
                const float* in = first.data() + m0 * (b + k1 * c);
                float* t = second.data() + m0 * (y + m1 * c);
                for (std::size_t i = 0; i < m0; ++i) t[i] = t[i] + w * in[i];
            }
    const std::size_t plane = m0 * m1;
    base.assign(plane * m2, 0.f);
    for (std::size_t z = 0; z < m2; ++z)
        for (std::size_t c = 0; c < k2; ++c) {
            const float w = u[2][z + m2 * c];
            const float* in = second.data() + plane * c;
            float* t = base.data() + plane * z;
            for (std::size_t i = 0; i < plane; ++i) t[i] = t[i] + w * in[i];
        }
    apply_floor(floor, base.data(), base.size());
    if (dtype_is_float(type)) return;
    // as_sample's rounding, inline: clamped to the type's whole range first, then rounded to
    // nearest even by the 1.5·2^23 trick (exact for |v| < 2^22; no fused or reordered operation
    // here). as_sample rounds first and clamps then; with whole bounds the two orders agree.
    const float lo = float(dtype_lowest(type)), hi = float(dtype_highest(type)), magic = 12582912.f;
    for (float& v : base) {
        const float c = v < lo ? lo : v > hi ? hi : v;  // NaN stays NaN, as in as_sample
        v = (c + magic) - magic;
    }
}

std::vector<std::int32_t> residual_codes(std::span<const float> original, std::span<const float> base, float step,
                                         double max_error, DType type) {
    if (original.size() != base.size()) throw InvalidArgument("residual_codes: original and base differ in size");
    std::vector<std::int32_t> codes(base.size());
    for (std::size_t i = 0; i < base.size(); ++i) {
        const double q = std::round((double(original[i]) - double(base[i])) / double(step));
        if (!(std::abs(q) <= double(kMaxCoefficientCode)))
            throw InvalidArgument("max error " + std::to_string(max_error) + " is too small for values of " + std::to_string(original[i]) +
                                  ": a residual code would exceed 2^30");
        codes[i] = static_cast<std::int32_t>(q);
    }
    // The decoder's float arithmetic decides: all voxels decoded at once, then a code moved by one
    // where it rounds outside the bound (apply_residual is element-wise: the same floats as one
    // voxel at a time).
    std::vector<float> decoded(base.size());
    apply_residual(base, codes, step, type, decoded.data());
    for (std::size_t i = 0; i < base.size(); ++i) {
        if (!(std::abs(double(decoded[i]) - double(original[i])) > max_error)) continue;
        const auto error = [&](std::int32_t c) {
            const std::int32_t one[1] = {c};
            float value = 0;
            apply_residual(base.subspan(i, 1), one, step, type, &value);
            return std::abs(double(value) - double(original[i]));
        };
        if (error(codes[i] + 1) <= max_error) codes[i] += 1;
        else if (error(codes[i] - 1) <= max_error) codes[i] -= 1;
        else throw Error("residual: float rounding leaves a voxel outside the bound " + std::to_string(max_error));
    }
    return codes;
}

void apply_residual(std::span<const float> base, std::span<const std::int32_t> codes, float step, DType type, float* out) {
    if (dtype_is_float(type)) {
        // In double, then rounded once: residual_step leaves room for that rounding.
        for (std::size_t i = 0; i < base.size(); ++i) out[i] = float(double(base[i]) + double(step) * double(codes[i]));
        return;
    }
    // Integer types: base and step are whole and small, so the sum is exact in double.
    const double lo = dtype_lowest(type), hi = dtype_highest(type);
    for (std::size_t i = 0; i < base.size(); ++i)
        out[i] = float(std::clamp(double(base[i]) + double(step) * double(codes[i]), lo, hi));
}

namespace {

// Version 1 (container version 5): the magnitude classes (0, 1, 2 and above) of the codes at
// x-1, y-1 and z-1 summed (0..6), times whether the base snapped to the brick's floor (those are
// mostly exact); fixed-rate models, an equiprobable sign.
constexpr unsigned kV1Sums = 7, kV1Contexts = 2 * kV1Sums;

// Version 2: log bins of the face neighbours' summed magnitudes × log bins of the base's height
// above the box's lowest base, in half steps × the floor snap; the sign in the contexts of the
// face neighbours' signs × whether |q| > 1; fast-start models. Measured in docs/decisions.md,
// "Residual contexts".
constexpr unsigned kV2Bins = 12, kV2Contexts = kV2Bins * kV2Bins * 2, kV2SignContexts = 27 * 2;

// A non-zero code's sign model: its neighbours' signs, and whether |code| > 1.
unsigned sign_model(unsigned sign_context, std::uint64_t magnitude) { return sign_context + (magnitude > 1 ? 27 : 0); }

// 0, 1, 2, 3, then two bins an octave (4-5, 6-7, 8-11, 12-15, 16-23, ...), the last one open.
constexpr unsigned log_bin(std::uint32_t v) {
    if (v < 4) return v;
    const unsigned e = 31u - unsigned(__builtin_clz(v));
    const unsigned b = 2 * e + ((v >> (e - 1)) & 1u);
    return b < kV2Bins ? b : kV2Bins - 1;
}

// log_bin of a sum of three magnitudes of at most 255, looked up (the decoder asks once a voxel).
constexpr auto kSumBin = [] {
    std::array<std::uint8_t, 3 * 255 + 1> t{};
    for (std::uint32_t v = 0; v < t.size(); ++v) t[v] = static_cast<std::uint8_t>(log_bin(v));
    return t;
}();

// Calls code = f(i, context, sign_context) for every voxel of the box in order (f returns voxel
// i's code), the contexts from the codes before it and the base.
template <class F>
void visit(ResidualCoding coding, const std::array<std::uint32_t, 3>& size, std::span<const float> base, const BrickFloor& floor,
           float step, F&& f) {
    const std::size_t nx = size[0], ny = size[1], nz = size[2];
    const float snap = floor.active ? floor.value : std::numeric_limits<float>::quiet_NaN();  // NaN: never equal
    const bool v1 = coding == ResidualCoding::v1;
    // The part of each voxel's context that does not depend on the codes, in a pass of its own.
    thread_local std::vector<std::uint8_t> fixed_part;
    fixed_part.resize(base.size());
    if (v1) {
        for (std::size_t i = 0; i < base.size(); ++i) fixed_part[i] = base[i] == snap ? kV1Sums : 0;
    } else {
        const double lowest = base.empty() ? 0.0 : double(*std::min_element(base.begin(), base.end()));
        const double half_steps = 2.0 / double(step);
        for (std::size_t i = 0; i < base.size(); ++i) {
            const double height = (double(base[i]) - lowest) * half_steps;
            fixed_part[i] = static_cast<std::uint8_t>(log_bin(height < 65535.0 ? unsigned(height) : 65535u) * 2 + (base[i] == snap ? 1 : 0));
        }
    }
    // Magnitudes (min(|code|, 2) for version 1, else min(|code|, 255)) and signs (-1, 0, 1) of the
    // codes so far, in arrays with a zero plane, row and column before the box: a neighbour outside
    // it reads 0.
    const std::size_t px = nx + 1, pplane = px * (ny + 1);
    thread_local std::vector<std::uint8_t> magnitude_store;
    thread_local std::vector<std::int8_t> sign_store;
    magnitude_store.assign(pplane * (nz + 1), 0);
    sign_store.assign(pplane * (nz + 1), 0);
    std::uint8_t* const magnitudes = magnitude_store.data();
    std::int8_t* const signs = sign_store.data();
    const std::uint8_t* const fixed = fixed_part.data();
    const std::uint32_t cap = v1 ? 2 : 255;
    std::size_t i = 0;
    for (std::size_t z = 0; z < nz; ++z)
        for (std::size_t y = 0; y < ny; ++y) {
            std::size_t at = 1 + px * (y + 1) + pplane * (z + 1);
            for (std::size_t x = 0; x < nx; ++x, ++i, ++at) {
                const unsigned sum = unsigned(magnitudes[at - 1]) + magnitudes[at - px] + magnitudes[at - pplane];
                unsigned context, sign_context = 0;
                if (v1) {
                    context = sum + fixed[i];
                } else {
                    context = kSumBin[sum] * (2 * kV2Bins) + fixed[i];
                    sign_context = unsigned(signs[at - 1] + 1) * 9 + unsigned(signs[at - px] + 1) * 3 + unsigned(signs[at - pplane] + 1);
                }
                const std::int32_t code = f(i, context, sign_context);
                const std::uint32_t m = code < 0 ? 0u - std::uint32_t(code) : std::uint32_t(code);
                magnitudes[at] = static_cast<std::uint8_t>(m < cap ? m : cap);
                signs[at] = static_cast<std::int8_t>(code > 0 ? 1 : code < 0 ? -1 : 0);
            }
        }
}

void check_sizes(const std::array<std::uint32_t, 3>& size, std::span<const float> base, float step) {
    if (std::size_t(size[0]) * size[1] * size[2] != base.size()) throw InvalidArgument("residual: the base does not fit the box");
    if (!(step > 0) || !std::isfinite(step)) throw InvalidArgument("residual: the step is not finite and positive");
}

}  // namespace

std::vector<unsigned char> encode_residual(std::span<const std::int32_t> codes, const std::array<std::uint32_t, 3>& size,
                                           std::span<const float> base, const BrickFloor& floor, float step, ResidualCoding coding) {
    check_sizes(size, base, step);
    if (codes.size() != base.size()) throw InvalidArgument("residual: the codes do not fit the box");
    RangeEncoder encoder;
    if (coding == ResidualCoding::v1) {
        std::vector<IntegerModel> models(kV1Contexts);
        visit(coding, size, base, floor, step, [&](std::size_t i, unsigned context, unsigned) {
            if (std::llabs(codes[i]) > kMaxCoefficientCode) throw InvalidArgument("residual: a code above 2^30");
            encode_integer(encoder, models[context], codes[i]);
            return codes[i];
        });
    } else {
        std::vector<FastStartIntegerModel> models(kV2Contexts);
        std::vector<FastStartBitModel> sign_models(kV2SignContexts);
        visit(coding, size, base, floor, step, [&](std::size_t i, unsigned context, unsigned sign_context) {
            const std::uint64_t m = std::uint64_t(std::llabs(codes[i]));
            if (m > kMaxCoefficientCode) throw InvalidArgument("residual: a code above 2^30");
            encode_magnitude(encoder, models[context], m);
            if (m) encoder.encode(sign_models[sign_model(sign_context, m)], codes[i] < 0 ? 1u : 0u);
            return codes[i];
        });
    }
    return encoder.finish();
}

void decode_residual(std::span<const unsigned char> bytes, const std::array<std::uint32_t, 3>& size, std::span<const float> base,
                     const BrickFloor& floor, float step, ResidualCoding coding, std::vector<std::int32_t>& codes, const std::string& what) {
    check_sizes(size, base, step);
    codes.assign(base.size(), 0);
    RangeDecoder decoder(bytes);
    if (coding == ResidualCoding::v1) {
        std::vector<IntegerModel> models(kV1Contexts);
        visit(coding, size, base, floor, step,
              [&](std::size_t i, unsigned context, unsigned) { return codes[i] = decode_integer(decoder, models[context], what); });
    } else {
        std::vector<FastStartIntegerModel> models(kV2Contexts);
        std::vector<FastStartBitModel> sign_models(kV2SignContexts);
        visit(coding, size, base, floor, step, [&](std::size_t i, unsigned context, unsigned sign_context) {
            const std::uint32_t m = decode_magnitude(decoder, models[context], what);
            if (m == 0) return codes[i] = 0;
            const bool negative = decoder.decode(sign_models[sign_model(sign_context, m)]) != 0;
            return codes[i] = negative ? -std::int32_t(m) : std::int32_t(m);
        });
    }
    if (!decoder.finished_exactly()) throw FormatError(what + ": residual stream is corrupt or longer than its codes");
}

CodedResidual code_residual(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const ResidualBox& box,
                            const BrickFloor& floor, DType type, double max_error, std::span<const float> original,
                            double finer_lambda) {
    if (original.size() != box.voxels()) throw InvalidArgument("code_residual: the original does not fit the box");
    double magnitude = 0;
    for (const float v : original) magnitude = std::max(magnitude, double(std::abs(v)));
    std::vector<float> base;
    residual_base(payload, factors, box, floor, type, base);
    const auto code = [&](double bound) {
        CodedResidual r;
        r.bound = dtype_is_float(type) ? bound : std::floor(bound);
        r.step = residual_step(bound, type, magnitude + 2 * bound);
        const std::vector<std::int32_t> codes = residual_codes(original, base, r.step, bound, type);
        r.stream = encode_residual(codes, box.size, base, floor, r.step, r.coding);
        r.decoded.resize(base.size());
        apply_residual(base, codes, r.step, type, r.decoded.data());
        return r;
    };
    CodedResidual r = code(max_error);
    if (!(finer_lambda >= 0) || dtype_is_float(type) || r.bound < 1) return r;
    // Mixed bounds: the finer bound where its error saved is worth its bits at this slope.
    CodedResidual finer = code(r.bound - 1);
    const auto squared = [&](const CodedResidual& c) {
        double sum = 0;
        for (std::size_t i = 0; i < original.size(); ++i) sum += (double(c.decoded[i]) - original[i]) * (double(c.decoded[i]) - original[i]);
        return sum;
    };
    const double saved = squared(r) - squared(finer), bits = 8.0 * (double(finer.stream.size()) - double(r.stream.size()));
    CodedResidual& kept = std::isfinite(finer_lambda) && saved > finer_lambda * bits ? finer : r;  // +inf: the trade alone
    kept.finer_saved = saved, kept.finer_bits = bits;
    return std::move(kept);
}

void check_max_error(double max_error, bool coded, DType type) {
    if (max_error < 0) return;
    if (!coded) throw InvalidArgument("a max error needs the rate–distortion mode (a core step)");
    (void)residual_step(max_error, type);  // NaN, a bound or a type it cannot hold
}

bool residual_applies(const BrickPayload& payload, std::size_t rank) {
    const auto& r = payload.ranks();
    return payload.has_residual() && (rank == 0 || rank >= *std::max_element(r.begin(), r.end()));
}

void apply_brick_residual(const BrickPayload& payload, std::span<const TensorView<const float>> factors, const BrickFloor& floor,
                          DType type, float* cube, std::size_t edge, const std::string& what) {
    if (!payload.has_residual()) return;
    const ResidualSection& r = payload.residual();
    for (std::size_t n = 0; n < 3; ++n)
        if (std::size_t(r.box.begin[n]) + r.box.size[n] > edge) throw FormatError(what + ": residual box leaves the brick");
    thread_local std::vector<float> base, exact;
    thread_local std::vector<std::int32_t> codes;
    residual_base(payload, factors, r.box, floor, type, base);
    decode_residual(r.bytes, r.box.size, base, floor, r.step, r.coding, codes, what);
    exact.resize(base.size());
    apply_residual(base, codes, r.step, type, exact.data());
    const std::size_t nx = r.box.size[0], ny = r.box.size[1], nz = r.box.size[2];
    for (std::size_t z = 0; z < nz; ++z)
        for (std::size_t y = 0; y < ny; ++y)
            std::copy_n(exact.data() + nx * (y + ny * z), nx,
                        cube + r.box.begin[0] + edge * (r.box.begin[1] + y + edge * (r.box.begin[2] + z)));
}

}  // namespace tamr
