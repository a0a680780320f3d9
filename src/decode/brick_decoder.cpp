#include "tamr/decode/brick_decoder.hpp"

#include <algorithm>
#include <string>

#include "tamr/core/error.hpp"
#include "tamr/tensor/ttm.hpp"

namespace tamr {

double BrickDecoder::flops(std::size_t size, std::size_t k) {
    const double s = double(size), r = double(k);
    return 2 * s * r * r * r + 2 * s * s * r * r + 2 * s * s * s * r;
}

void BrickDecoder::decode(const BrickPayload& payload, std::size_t k, float* out) {
    if (payload.kind() != PayloadKind::factors_and_core)
        throw InvalidArgument("brick decoder: a core-only payload needs the global bases");
    const auto& dims = payload.dims();
    const auto& ranks = payload.ranks();
    const std::size_t stored = *std::min_element(ranks.begin(), ranks.end());
    if (k == 0) k = stored;
    if (k > stored) throw InvalidArgument("brick decoder: rank " + std::to_string(k) + " above the stored " + std::to_string(stored));
    core_.resize(Shape{k, k, k});
    payload.core({k, k, k}, core_.data());
    for (std::size_t n = 0; n < 3; ++n) {
        factors_[n].resize(Shape{dims[n], k});
        payload.factor(n, k, factors_[n].data());
    }
    // Mode 1 first, then 2, then 3: each product grows one mode from K to S.
    first_.resize(Shape{dims[0], k, k});
    ttm<float>(core_.view(), 0, factors_[0].view(), Op::none, first_.view());
    second_.resize(Shape{dims[0], dims[1], k});
    ttm<float>(first_.view(), 1, factors_[1].view(), Op::none, second_.view());
    ttm<float>(second_.view(), 2, factors_[2].view(), Op::none, TensorView<float>(out, Shape{dims[0], dims[1], dims[2]}));
}

void BrickDecoder::decode(const BrickPayload& payload, std::size_t k, std::span<const TensorView<const float>, 3> factors,
                          float* out) {
    if (payload.kind() != PayloadKind::core_only) throw InvalidArgument("brick decoder: global bases given for a model-1 payload");
    const auto& ranks = payload.ranks();
    std::array<std::size_t, 3> kn{};
    for (std::size_t n = 0; n < 3; ++n) {
        if (factors[n].order() != 2 || factors[n].dim(1) != ranks[n] || !factors[n].is_contiguous())
            throw InvalidArgument("brick decoder: basis " + std::to_string(n + 1) + " does not match the core");
        kn[n] = k == 0 ? ranks[n] : std::min<std::size_t>(k, ranks[n]);
    }
    const std::size_t sx = factors[0].dim(0), sy = factors[1].dim(0), sz = factors[2].dim(0);
    core_.resize(Shape{kn[0], kn[1], kn[2]});
    payload.core(kn, core_.data());
    // The leading K columns of a column-major basis are its first S K values.
    const TensorView<const float> u0(factors[0].data(), Shape{sx, kn[0]});
    const TensorView<const float> u1(factors[1].data(), Shape{sy, kn[1]});
    const TensorView<const float> u2(factors[2].data(), Shape{sz, kn[2]});
    first_.resize(Shape{sx, kn[1], kn[2]});
    ttm<float>(core_.view(), 0, u0, Op::none, first_.view());
    second_.resize(Shape{sx, sy, kn[2]});
    ttm<float>(first_.view(), 1, u1, Op::none, second_.view());
    ttm<float>(second_.view(), 2, u2, Op::none, TensorView<float>(out, Shape{sx, sy, sz}));
}

}  // namespace tamr
