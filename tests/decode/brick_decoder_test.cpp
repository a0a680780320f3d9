#include "tamr/decode/brick_decoder.hpp"

#include <gtest/gtest.h>

#include "support/planted.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {
namespace {

TEST(BrickDecoder, EqualsTheReconstructionOfTheTruncatedDecodedModelAtEveryRank) {
    const Tensor<float> a = Tensor<float>::from(test::planted_tensor<double>(Shape{32, 32, 32}, {12, 12, 12}, 3).view());
    const TuckerModel<float> m = hooi<float>(a.view(), std::vector<std::size_t>(3, 12), {}).model;
    BrickDecoder decoder;
    std::vector<float> out(32 * 32 * 32);
    for (const char* scheme : {"U:32 B:32", "U:16lin B:8logs+"}) {
        const auto bytes = encode_brick(m, parse_quantization_scheme(scheme));
        const BrickPayload p = BrickPayload::parse(bytes);
        const TuckerModel<float> decoded = p.model();
        // Ranks down and up again: the reused buffers must not leak state between calls.
        for (std::size_t k : {12u, 5u, 1u, 9u, 12u}) {
            decoder.decode(p, k, out.data());
            const Tensor<float> reference = reconstruct(decoded.truncated(std::vector<std::size_t>(3, k)));
            double worst = 0;
            for (std::size_t i = 0; i < out.size(); ++i) worst = std::max(worst, double(std::abs(out[i] - reference.data()[i])));
            EXPECT_LT(worst, 1e-4) << scheme << " k " << k;
        }
    }
    const auto float_bytes = encode_brick(m, parse_quantization_scheme("U:32 B:32"));
    const BrickPayload p = BrickPayload::parse(float_bytes);
    EXPECT_THROW(decoder.decode(p, 13, out.data()), InvalidArgument);
    EXPECT_DOUBLE_EQ(BrickDecoder::flops(64, 32), 2.0 * 64 * 32 * 32 * 32 + 2.0 * 64 * 64 * 32 * 32 + 2.0 * 64 * 64 * 64 * 32);
}

}  // namespace
}  // namespace tamr
