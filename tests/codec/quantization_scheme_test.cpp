#include "tamr/codec/quantization_scheme.hpp"

#include <gtest/gtest.h>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

TEST(QuantizationScheme, ThesisNamesParseAndRoundTrip) {
    const QuantizationScheme best = parse_quantization_scheme("U:16lin B:8log+");
    EXPECT_EQ(best.factor_bits, 16u);
    EXPECT_EQ(best.core_bits, 8u);
    EXPECT_EQ(best.core, CoreQuantization::log);
    EXPECT_TRUE(best.hot_corner);
    EXPECT_EQ(best, thesis_quantization_scheme());
    EXPECT_EQ(default_quantization_scheme().name(), "U:16lin B:8logs+");
    const QuantizationScheme ref = parse_quantization_scheme("U:32 B:32");
    EXPECT_EQ(ref.factor_bits, 32u);
    EXPECT_EQ(ref.core, CoreQuantization::float32);
    for (const char* name : {"U:16lin B:8log+", "U:8lin B:8lin", "U:32 B:32", "U:16lin B:12log", "U:8lin B:16lin",
                             "U:16lin B:8logs+", "U:16lin B:8lin+"})
        EXPECT_EQ(parse_quantization_scheme(name).name(), name);
    EXPECT_EQ(parse_quantization_scheme("B:8lin U:8lin").name(), "U:8lin B:8lin");
}

TEST(QuantizationScheme, BadNamesAreRejectedWithTheAcceptedForms) {
    for (const char* bad : {"", "U:12lin", "B:7log", "U:16log B:8log", "X:8", "B:8log U", "B:32+", "U:16lin U:8lin"}) {
        try {
            parse_quantization_scheme(bad);
            ADD_FAILURE() << "accepted '" << bad << "'";
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("U:16lin B:8log+"), std::string::npos) << e.what();
        }
    }
}

}  // namespace
}  // namespace tamr
