#include "tamr/codec/coefficient_coder.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <memory>

#include "tamr/codec/range_coder.hpp"
#include "tamr/core/error.hpp"

namespace tamr {

void QuantizedTucker::allocate() {
    for (std::size_t n = 0; n < 3; ++n) {
        factors[n].assign(has_factors() ? std::size_t(dims[n]) * ranks[n] : 0, 0);
        factor_exponents[n].assign(has_factors() ? ranks[n] : 0, 0);
    }
    core.assign(core_size(), 0);
}

namespace {

// Contexts of a core entry: how far it lies from the hot corner (i + j + k, in bands) and how
// large its already coded neighbours (i-1, j, k), (i, j-1, k), (i, j, k-1) are. Measured in
// docs/decisions.md, "Entropy coding".
constexpr unsigned kBands = 10, kNeighbourClasses = 7, kResidualClasses = 7;

// The band of i + j + k: bands end after 0, 1, 2, 4, 7, 11, 17, 26, 40; and the magnitude
// classes 0, 1, 2, 3..4, 5..8, 9..16, above. Both are part of the format (docs/format.md): the
// rules below define them, the decoder looks them up (it asks once per coefficient).
constexpr unsigned band_rule(std::size_t distance) {
    constexpr std::size_t limits[kBands - 1] = {0, 1, 2, 4, 7, 11, 17, 26, 40};
    unsigned b = 0;
    while (b < kBands - 1 && distance > limits[b]) ++b;
    return b;
}

constexpr unsigned class_rule(std::uint64_t m) { return m <= 2 ? unsigned(m) : m <= 4 ? 3 : m <= 8 ? 4 : m <= 16 ? 5 : 6; }

template <std::size_t N, class Rule>
constexpr std::array<std::uint8_t, N> table_of(Rule rule) {
    std::array<std::uint8_t, N> t{};
    for (std::size_t i = 0; i < N; ++i) t[i] = static_cast<std::uint8_t>(rule(i));
    return t;
}

constexpr auto kBandOf = table_of<42>(band_rule);    // distances past 40 share band 9
constexpr auto kClassOf = table_of<18>(class_rule);  // magnitudes past 16 share class 6
static_assert(band_rule(1u << 20) == kBandOf[41] && class_rule(1u << 20) == kClassOf[17]);

unsigned band(std::size_t distance) { return kBandOf[distance < 41 ? distance : 41]; }

unsigned magnitude_class(std::uint64_t m) { return kClassOf[m < 17 ? m : 17]; }

struct Models {
    std::array<IntegerModel, kBands * kNeighbourClasses> core;
    std::array<IntegerModel, 2 * kResidualClasses> factor;  // raw or row-delta, by the previous residual
    IntegerModel exponent;
    BitModel predictor;
};

// Visits the core entries of shell m inside the rank box in raster order (z, y, x), so each
// entry's lower neighbours come before it.
template <class F>
void for_each_in_shell(std::size_t m, const std::array<std::uint32_t, 3>& r, F&& f) {
    for (std::size_t k = 0; k <= m && k < r[2]; ++k)
        for (std::size_t j = 0; j <= m && j < r[1]; ++j) {
            if (k == m || j == m) {
                for (std::size_t i = 0; i <= m && i < r[0]; ++i) f(i, j, k);
            } else if (m < r[0]) {
                f(m, j, k);
            }
        }
}

std::uint64_t neighbour_sum(const std::vector<std::int32_t>& core, const std::array<std::uint32_t, 3>& r, std::size_t i,
                            std::size_t j, std::size_t k) {
    const std::size_t at = i + r[0] * (j + std::size_t(r[1]) * k);
    std::uint64_t s = 0;
    if (i) s += std::uint64_t(std::llabs(core[at - 1]));
    if (j) s += std::uint64_t(std::llabs(core[at - r[0]]));
    if (k) s += std::uint64_t(std::llabs(core[at - std::size_t(r[0]) * r[1]]));
    return s;
}

IntegerModel& core_model(Models& m, std::size_t i, std::size_t j, std::size_t k, std::uint64_t neighbours) {
    return m.core[band(i + j + k) * kNeighbourClasses + magnitude_class(neighbours)];
}

// The cost proxy that picks a column's predictor: about the bits of each residual.
double column_cost(const std::int32_t* column, std::size_t rows, bool delta) {
    double bits = 0;
    for (std::size_t r = 0; r < rows; ++r) {
        const std::int64_t v = delta && r ? std::int64_t(column[r]) - column[r - 1] : column[r];
        bits += std::log2(1.0 + double(std::llabs(v)));
    }
    return bits;
}

}  // namespace

namespace {

enum Part : std::size_t { kFactorSteps, kFactorValues, kCoreZeros, kCoreValues };

// One factor column: its step exponent as the difference to the mode's previous one, the
// predictor (values or row differences, whichever the cost proxy prefers) and the residuals.
template <class Encoder, class Mark>
void encode_column(Encoder& enc, Models& models, const std::int32_t* column, std::size_t rows, int exponent, int& previous_exponent,
                   Mark&& mark) {
    mark(kFactorSteps);
    encode_integer(enc, models.exponent, exponent - previous_exponent);
    previous_exponent = exponent;
    const bool delta = column_cost(column, rows, true) < column_cost(column, rows, false);
    enc.encode(models.predictor, delta);
    mark(kFactorValues);
    std::uint64_t last = 0;
    for (std::size_t row = 0; row < rows; ++row) {
        const std::int64_t v = delta && row ? std::int64_t(column[row]) - column[row - 1] : column[row];
        assert(std::llabs(v) <= 2 * kMaxCoefficientCode);
        encode_integer(enc, models.factor[(delta ? kResidualClasses : 0) + magnitude_class(last)], v);
        last = std::uint64_t(std::llabs(v));
    }
}

std::uint8_t decode_column(RangeDecoder& dec, Models& models, std::int32_t* column, std::size_t rows, int& previous_exponent,
                           const std::string& what) {
    const std::int64_t e = std::int64_t(previous_exponent) + decode_integer(dec, models.exponent, what);
    if (e < 0 || e > 255) throw FormatError(what + ": factor step exponent " + std::to_string(e) + " outside [0, 255]");
    previous_exponent = int(e);
    const bool delta = dec.decode(models.predictor) != 0;
    std::uint64_t last = 0;
    for (std::size_t row = 0; row < rows; ++row) {
        const std::int64_t v = decode_integer(dec, models.factor[(delta ? kResidualClasses : 0) + magnitude_class(last)], what);
        const std::int64_t value = delta && row ? column[row - 1] + v : v;
        if (std::llabs(value) > kMaxCoefficientCode) throw FormatError(what + ": factor code out of range");
        column[row] = static_cast<std::int32_t>(value);
        last = std::uint64_t(std::llabs(v));
    }
    return static_cast<std::uint8_t>(e);
}

// The stream of all shells into `enc` (RangeEncoder, or BitCounter to see where the bits go);
// `mark(part)` is told what the next number is.
template <class Encoder, class Mark>
void encode_shells(Encoder& enc, const QuantizedTucker& q, Mark&& mark) {
    auto models = std::make_unique<Models>();
    const auto& r = q.ranks;
    const std::size_t shells = *std::max_element(r.begin(), r.end());
    std::array<int, 3> previous_exponent{0, 0, 0};
    for (std::size_t m = 0; m < shells; ++m) {
        for (std::size_t n = 0; n < 3 && q.has_factors(); ++n) {
            if (m >= r[n]) continue;
            encode_column(enc, *models, q.factors[n].data() + std::size_t(q.dims[n]) * m, q.dims[n], q.factor_exponents[n][m],
                          previous_exponent[n], mark);
        }
        for_each_in_shell(m, r, [&](std::size_t i, std::size_t j, std::size_t k) {
            const std::int32_t v = q.core[i + r[0] * (j + std::size_t(r[1]) * k)];
            assert(std::llabs(v) <= kMaxCoefficientCode);
            mark(v == 0 ? kCoreZeros : kCoreValues);
            encode_integer(enc, core_model(*models, i, j, k, neighbour_sum(q.core, r, i, j, k)), v);
        });
    }
}

}  // namespace

std::vector<unsigned char> encode_coefficients(const QuantizedTucker& q) {
    RangeEncoder enc;
    encode_shells(enc, q, [](std::size_t) {});
    return enc.finish();
}

CodedBits coded_bits(const QuantizedTucker& q) {
    BitCounter counter;
    CodedBits out;
    encode_shells(counter, q, [&](std::size_t part) {
        counter.into(part);
        out.core_zero_count += part == kCoreZeros;
        out.core_numbers += part == kCoreZeros || part == kCoreValues;
    });
    for (std::size_t n = 0; n < 3; ++n) out.factor_numbers += q.factors[n].size();
    const auto& b = counter.bits();
    out.factor_steps = b[kFactorSteps], out.factor_values = b[kFactorValues], out.core_zeros = b[kCoreZeros], out.core_values = b[kCoreValues];
    return out;
}

namespace {

// -log2(p / 4096) for p in [0, 4096]: what one binary decision costs at probability p.
const std::array<float, RangeDecoder::kProbabilityOne + 1>& decision_bits() {
    static const auto table = [] {
        std::array<float, RangeDecoder::kProbabilityOne + 1> t{};
        t[0] = 32.f;
        for (std::size_t p = 1; p < t.size(); ++p) t[p] = float(-std::log2(double(p) / double(RangeDecoder::kProbabilityOne)));
        return t;
    }();
    return table;
}

// The bits encode_integer would spend on a magnitude (and its sign) in `m`, without adapting it.
double integer_bits(const IntegerModel& m, std::uint64_t magnitude) {
    const auto& cost = decision_bits();
    constexpr auto one = RangeDecoder::kProbabilityOne;
    if (magnitude == 0) return cost[m.zero.p];
    const unsigned exponent = 63u - static_cast<unsigned>(__builtin_clzll(magnitude));
    double bits = cost[one - m.zero.p] + 1.0;  // the zero flag and the sign
    for (unsigned b = 0; b < exponent; ++b) bits += cost[one - m.exponent[b].p];
    if (exponent < IntegerModel::kMaxExponent) bits += cost[m.exponent[exponent].p];
    if (exponent > 0) {
        const BitModel& top = m.mantissa[exponent];
        bits += ((magnitude >> (exponent - 1)) & 1u) ? cost[one - top.p] : cost[top.p];
        bits += double(exponent - 1);
    }
    return bits;
}

}  // namespace

void optimize_core_codes(QuantizedTucker& q, std::span<const double> scaled, double lambda) {
    assert(scaled.size() == q.core.size());
    auto models = std::make_unique<Models>();
    ModelAdapter adapt;
    const auto& r = q.ranks;
    const std::size_t shells = *std::max_element(r.begin(), r.end());
    for (std::size_t m = 0; m < shells; ++m)
        for_each_in_shell(m, r, [&](std::size_t i, std::size_t j, std::size_t k) {
            const std::size_t at = i + r[0] * (j + std::size_t(r[1]) * k);
            IntegerModel& model = core_model(*models, i, j, k, neighbour_sum(q.core, r, i, j, k));
            std::int32_t& c = q.core[at];
            if (c != 0) {
                const double y = std::fabs(scaled[at]);
                const auto cost = [&](std::uint64_t m) { return (y - double(m)) * (y - double(m)) + lambda * integer_bits(model, m); };
                const std::uint64_t magnitude = std::uint64_t(std::llabs(c));
                std::uint64_t best = magnitude;
                double best_cost = cost(magnitude);
                if (const double down = cost(magnitude - 1); down < best_cost) best = magnitude - 1, best_cost = down;
                if (magnitude > 1 && cost(0) < best_cost) best = 0;
                c = static_cast<std::int32_t>(c < 0 ? -std::int64_t(best) : std::int64_t(best));
            }
            encode_integer(adapt, model, c);
        });
}

namespace {

// The core entries of shell m, decoded in for_each_in_shell's order with the same contexts as
// neighbour_sum and core_model give, but read from `magnitudes`: each decoded |code| saturated at
// 17, in a box one larger than the core along each axis with a zero plane before it, so the three
// lower neighbours need no bounds tests. The class of the sum is the same: a sum of saturated
// magnitudes reaches 17 exactly where the true sum does, and every sum from 17 on is class 6.
void decode_core_shell(RangeDecoder& dec, Models& models, QuantizedTucker& q, std::size_t m, std::uint8_t* magnitudes,
                       const std::string& what) {
    const auto& r = q.ranks;
    const std::size_t py = std::size_t(r[0]) + 1, pz = py * (std::size_t(r[1]) + 1);
    const std::size_t iend = std::min<std::size_t>(m + 1, r[0]), jend = std::min<std::size_t>(m + 1, r[1]),
                      kend = std::min<std::size_t>(m + 1, r[2]);
    for (std::size_t k = 0; k < kend; ++k)
        for (std::size_t j = 0; j < jend; ++j) {
            // A whole row where the shell's face is (k = m or j = m), else its one entry at x = m.
            const std::size_t i0 = k == m || j == m ? 0 : m;
            std::int32_t* out = q.core.data() + std::size_t(r[0]) * (j + std::size_t(r[1]) * k);
            std::uint8_t* row = magnitudes + pz * (k + 1) + py * (j + 1) + 1;
            for (std::size_t i = i0; i < iend; ++i) {
                std::uint8_t* const at = row + i;  // its neighbours lie before it, inside the padded box
                const unsigned sum = unsigned(at[-1]) + *(at - py) + *(at - pz);
                IntegerModel& model = models.core[band(i + j + k) * kNeighbourClasses + kClassOf[sum < 17 ? sum : 17]];
                // A zero (most of the core) leaves both arrays as allocated: zero.
                if (dec.decode(model.zero) == 0) continue;
                const std::int32_t v = decode_nonzero_integer(dec, model, what);
                const std::uint32_t magnitude = v < 0 ? 0u - std::uint32_t(v) : std::uint32_t(v);
                if (magnitude > kMaxCoefficientCode) throw FormatError(what + ": core code out of range");
                out[i] = v;
                *at = static_cast<std::uint8_t>(magnitude < 17 ? magnitude : 17);
            }
        }
}

}  // namespace

void decode_coefficients(std::span<const unsigned char> bytes, QuantizedTucker& q, std::size_t shells,
                         const std::string& what) {
    // Every coded number costs at least one binary decision of at least -log2(4065/4096) bits
    // (0.011): a stream cannot hold more than ~730 numbers per byte. Checked before allocating,
    // so a short payload claiming a huge core is refused at once (no decompression bomb).
    std::uint64_t numbers = std::uint64_t(q.ranks[0]) * q.ranks[1] * q.ranks[2];
    for (std::size_t n = 0; n < 3; ++n) numbers += std::uint64_t(q.dims[n]) * q.ranks[n] + q.ranks[n];
    if (numbers > 730 * std::uint64_t(bytes.size()) + 64)
        throw FormatError(what + ": " + std::to_string(bytes.size()) + " coded bytes cannot hold " + std::to_string(numbers) +
                          " coefficients");
    q.allocate();
    auto models = std::make_unique<Models>();
    std::vector<std::uint8_t> magnitudes(std::size_t(q.ranks[0] + 1) * (q.ranks[1] + 1) * (q.ranks[2] + 1), 0);
    RangeDecoder dec(bytes);
    const auto& r = q.ranks;
    const std::size_t all = *std::max_element(r.begin(), r.end());
    const std::size_t count = std::min(shells, all);
    std::array<int, 3> previous_exponent{0, 0, 0};
    for (std::size_t m = 0; m < count; ++m) {
        for (std::size_t n = 0; n < 3 && q.has_factors(); ++n) {
            if (m >= r[n]) continue;
            q.factor_exponents[n][m] =
                decode_column(dec, *models, q.factors[n].data() + std::size_t(q.dims[n]) * m, q.dims[n], previous_exponent[n], what);
        }
        decode_core_shell(dec, *models, q, m, magnitudes.data(), what);
        // A stream that ran out decodes as zeros from then on: stop at the shell where it did.
        if (dec.overran()) throw FormatError(what + ": coded coefficients are truncated or corrupt");
    }
    if (dec.overran() || (count == all && !dec.finished_exactly())) throw FormatError(what + ": coded coefficients are truncated or corrupt");
}

std::vector<unsigned char> encode_columns(std::span<const std::int32_t> codes, std::size_t rows,
                                          std::span<const std::uint8_t> exponents) {
    assert(codes.size() == rows * exponents.size());
    auto models = std::make_unique<Models>();
    RangeEncoder enc;
    int previous_exponent = 0;
    for (std::size_t c = 0; c < exponents.size(); ++c)
        encode_column(enc, *models, codes.data() + rows * c, rows, exponents[c], previous_exponent, [](std::size_t) {});
    return enc.finish();
}

void decode_columns(std::span<const unsigned char> bytes, std::size_t rows, std::size_t columns, std::vector<std::int32_t>& codes,
                    std::vector<std::uint8_t>& exponents, const std::string& what) {
    // As decode_coefficients: at most ~730 numbers per byte, checked before allocating.
    if (std::uint64_t(rows + 1) * columns > 730 * std::uint64_t(bytes.size()) + 64)
        throw FormatError(what + ": " + std::to_string(bytes.size()) + " coded bytes cannot hold " + std::to_string(columns) + " columns of " +
                          std::to_string(rows) + " rows");
    codes.assign(rows * columns, 0);
    exponents.assign(columns, 0);
    auto models = std::make_unique<Models>();
    RangeDecoder dec(bytes);
    int previous_exponent = 0;
    for (std::size_t c = 0; c < columns; ++c) {
        exponents[c] = decode_column(dec, *models, codes.data() + rows * c, rows, previous_exponent, what);
        if (dec.overran()) break;
    }
    if (!dec.finished_exactly()) throw FormatError(what + ": coded columns are truncated or corrupt");
}

}  // namespace tamr
