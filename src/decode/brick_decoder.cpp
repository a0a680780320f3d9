#include "tamr/decode/brick_decoder.hpp"

#include <algorithm>

#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/ttm.hpp"

namespace tamr {

void to_u16(const float* in, std::size_t count, float lo, float scale, std::uint16_t* out) {
    std::size_t i = 0;
#ifdef __SSE2__
    // Eight values at a time with SSE2 only (every x86-64): clamp, truncate, and pack with the
    // signed saturation of packs_epi32 on values biased by -32768, unbiased by a xor.
    const __m128 vlo = _mm_set1_ps(lo), vscale = _mm_set1_ps(scale), half = _mm_set1_ps(0.5f);
    const __m128 zero = _mm_setzero_ps(), top = _mm_set1_ps(65535.f);
    const __m128i bias = _mm_set1_epi32(32768), flip = _mm_set1_epi16(static_cast<short>(0x8000));
    for (; i + 8 <= count; i += 8) {
        __m128 a = _mm_add_ps(_mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(in + i), vlo), vscale), half);
        __m128 b = _mm_add_ps(_mm_mul_ps(_mm_sub_ps(_mm_loadu_ps(in + i + 4), vlo), vscale), half);
        a = _mm_min_ps(_mm_max_ps(a, zero), top);
        b = _mm_min_ps(_mm_max_ps(b, zero), top);
        const __m128i ia = _mm_sub_epi32(_mm_cvttps_epi32(a), bias), ib = _mm_sub_epi32(_mm_cvttps_epi32(b), bias);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i), _mm_xor_si128(_mm_packs_epi32(ia, ib), flip));
    }
#endif
    for (; i < count; ++i) {
        float v = (in[i] - lo) * scale + 0.5f;
        v = v < 0.f ? 0.f : v;
        v = v > 65535.f ? 65535.f : v;
        out[i] = static_cast<std::uint16_t>(static_cast<std::int32_t>(v));
    }
}

double BrickDecoder::flops(std::size_t size, std::size_t k) {
    const double s = double(size), r = double(k);
    return 2 * s * r * r * r + 2 * s * s * r * r + 2 * s * s * s * r;
}

BrickDecoder::Prepared BrickDecoder::prepare(const BrickPayload& payload, std::size_t k) {
    if (payload.kind() != PayloadKind::factors_and_core)
        throw InvalidArgument("brick decoder: a core-only payload needs the global bases");
    const auto& dims = payload.dims();
    const auto& ranks = payload.ranks();
    // Rank k keeps min(k, R_n) columns per mode (ranks differ per mode in coded payloads);
    // 0 keeps all.
    const std::size_t stored = *std::max_element(ranks.begin(), ranks.end());
    if (k > stored) throw InvalidArgument("brick decoder: rank " + std::to_string(k) + " above the stored " + std::to_string(stored));
    std::array<std::size_t, 3> kn{};
    for (std::size_t n = 0; n < 3; ++n) kn[n] = k == 0 ? ranks[n] : std::min<std::size_t>(k, ranks[n]);
    core_.resize(Shape{kn[0], kn[1], kn[2]});
    payload.core(kn, core_.data());
    for (std::size_t n = 0; n < 3; ++n) {
        factors_[n].resize(Shape{dims[n], kn[n]});
        payload.factor(n, kn[n], factors_[n].data());
    }
    // Mode 1 first, then 2 (then 3, in finish): each product grows one mode from K to S.
    first_.resize(Shape{dims[0], kn[1], kn[2]});
    ttm<float>(core_.view(), 0, factors_[0].view(), Op::none, first_.view());
    second_.resize(Shape{dims[0], dims[1], kn[2]});
    ttm<float>(first_.view(), 1, factors_[1].view(), Op::none, second_.view());
    return {factors_[2].view(), {dims[0], dims[1], dims[2]}};
}

BrickDecoder::Prepared BrickDecoder::prepare(const BrickPayload& payload, std::size_t k,
                                             std::span<const TensorView<const float>, 3> factors) {
    if (payload.kind() != PayloadKind::core_only) throw InvalidArgument("brick decoder: global bases given for a model-1 payload");
    const auto& ranks = payload.ranks();
    std::array<std::size_t, 3> kn{};
    for (std::size_t n = 0; n < 3; ++n) {
        if (factors[n].order() != 2 || factors[n].dim(1) < ranks[n] || !factors[n].is_contiguous())
            throw InvalidArgument("brick decoder: basis " + std::to_string(n + 1) + " does not match the core");
        kn[n] = k == 0 ? ranks[n] : std::min<std::size_t>(k, ranks[n]);
    }
    const std::size_t sx = factors[0].dim(0), sy = factors[1].dim(0), sz = factors[2].dim(0);
    core_.resize(Shape{kn[0], kn[1], kn[2]});
    payload.core(kn, core_.data());
    // The leading K columns of a column-major basis are its first S K values.
    const TensorView<const float> u0(factors[0].data(), Shape{sx, kn[0]});
    const TensorView<const float> u1(factors[1].data(), Shape{sy, kn[1]});
    first_.resize(Shape{sx, kn[1], kn[2]});
    ttm<float>(core_.view(), 0, u0, Op::none, first_.view());
    second_.resize(Shape{sx, sy, kn[2]});
    ttm<float>(first_.view(), 1, u1, Op::none, second_.view());
    return {TensorView<const float>(factors[2].data(), Shape{sz, kn[2]}), {sx, sy, sz}};
}

void BrickDecoder::finish(const Prepared& p, float* out) {
    ttm<float>(second_.view(), 2, p.last, Op::none, TensorView<float>(out, Shape{p.dims[0], p.dims[1], p.dims[2]}));
}

void BrickDecoder::finish(const Prepared& p, float lo, float scale, std::uint16_t* out, const BrickFloor& floor) {
    // The last product in z-chunks small enough to stay in L2, each converted at once: the
    // float brick never travels to memory and back.
    const std::size_t plane = p.dims[0] * p.dims[1], k = p.last.dim(1);
    const std::size_t chunk = std::max<std::size_t>(1, (std::size_t{64} << 10) / plane);
    chunk_.resize(Shape{plane, chunk});
    const TensorView<const float> a(second_.data(), Shape{plane, k});
    for (std::size_t z = 0; z < p.dims[2]; z += chunk) {
        const std::size_t depth = std::min(chunk, p.dims[2] - z);
        const std::array<std::size_t, 2> strides{1, p.last.stride(1)};
        const TensorView<const float> rows(p.last.data() + z, Shape{depth, k}, strides);
        gemm<float>(Op::none, Op::transpose, 1.f, a, rows, 0.f, TensorView<float>(chunk_.data(), Shape{plane, depth}));
        apply_floor(floor, chunk_.data(), plane * depth);
        to_u16(chunk_.data(), plane * depth, lo, scale, out + plane * z);
    }
}

void BrickDecoder::decode(const BrickPayload& payload, std::size_t k, float* out) { finish(prepare(payload, k), out); }

void BrickDecoder::decode(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors,
                          float* out) {
    finish(prepare(payload, k, factors), out);
}

void BrickDecoder::decode_u16(const BrickPayload& payload, std::size_t k, float lo, float scale, std::uint16_t* out,
                              const BrickFloor& floor) {
    finish(prepare(payload, k), lo, scale, out, floor);
}

void BrickDecoder::decode_u16(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors,
                              float lo, float scale, std::uint16_t* out, const BrickFloor& floor) {
    finish(prepare(payload, k, factors), lo, scale, out, floor);
}

}  // namespace tamr
