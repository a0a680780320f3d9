#include "tamr/hierarchy/global_bases.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "tamr/codec/coefficient_coder.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"
#include "tamr/tensor/lapack.hpp"

namespace tamr {

namespace {

constexpr std::uint32_t kMagic = 0x53414254;  // "TBAS"
constexpr std::uint32_t kVersion = 1;           // every block float32
constexpr std::uint32_t kQuantizedVersion = 2;  // blocks say their encoding
constexpr std::uint32_t kInnerRowsVersion = 3;  // int16, columns orthonormal over the decomposed rows
constexpr std::uint32_t kScaledVersion = 4;     // version 3 with two power-of-two scales per column
constexpr std::uint32_t kCodedVersion = 5;      // version 3 with a step per column, codes entropy coded
constexpr std::uint32_t kFloat32 = 0, kInt16 = 1, kCoded = 2;
constexpr float kInt16Scale = 32767.f;
constexpr std::size_t kHeaderBytes = 16, kBlockHeaderBytes = 16;
constexpr int kMinExponent = -16, kMaxExponent = 24;
// Coded bases (version 5): a column's step is this times the equal-slope one, step_L 2^L / s_j.
// Measured (docs/decisions.md, "Model-2 bases coded at their columns' steps"): 0.1 was best on
// the CTs, 0.02 on the dental volume; 0.05 is within 0.25 dB of the best on each.
constexpr double kCodedStepScale = 0.05;
constexpr int kMostCodedStep = 96;  // the finest coded step, 2^(-96/4)
// Damping of the border rows' least-squares extension, relative to the block's largest singular
// value: s / (s^2 + lambda^2) instead of 1 / s (docs/decisions.md, "Model-2 border rows on their
// own scale").
constexpr double kExtensionDamping = 1e-4, kExtensionFloor = 1e-3;

// The smallest e in [kMinExponent, kMaxExponent] with max_abs <= 2^e: a version-4 value is
// c / 32767 * 2^e, so the largest of its group takes at least half the 16-bit range.
int exponent_for(float max_abs) {
    int e = kMinExponent;
    while (e < kMaxExponent && max_abs > std::ldexp(1.f, e)) ++e;
    return e;
}

// A version-4 block's exponents: for column j, [j] over its decomposed rows and [cols + j] over
// its border rows. All 0 for the other versions.
std::vector<int> block_exponents(const RowBlock& b, bool scaled) {
    const std::size_t rows = b.basis.dim(0), cols = b.basis.dim(1);
    std::vector<int> e(2 * cols, 0);
    if (!scaled) return e;
    for (std::size_t j = 0; j < cols; ++j) {
        float inner = 0, border = 0;
        for (std::size_t r = 0; r < rows; ++r) {
            const bool decomposed = r >= b.decomposed[0] && r < b.decomposed[1];
            float& most = decomposed ? inner : border;
            most = std::max(most, std::abs(b.basis(r, j)));
        }
        e[j] = exponent_for(inner), e[cols + j] = exponent_for(border);
    }
    return e;
}

template <class T>
void put(std::vector<unsigned char>& out, T value) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    out.insert(out.end(), b, b + sizeof(T));
}

int exponent_of(const RowBlock& b, const std::vector<int>& e, std::size_t r, std::size_t j) {
    return r >= b.decomposed[0] && r < b.decomposed[1] ? e[j] : e[b.basis.dim(1) + j];
}

}  // namespace

Tensor<double> mipmap_rows(const Tensor<double>& factor) {
    const std::size_t rows = factor.dim(0), cols = factor.dim(1), half = (rows + 1) / 2;
    Tensor<double> out(Shape{half, cols}, uninitialized);
    for (std::size_t j = 0; j < cols; ++j)
        for (std::size_t i = 0; i < half; ++i)
            out(i, j) = 2 * i + 1 < rows ? 0.5 * (factor(2 * i, j) + factor(2 * i + 1, j)) : factor(2 * i, j);
    return out;
}

std::array<std::size_t, 2> GlobalBases::block_rows(const Octree& octree, std::size_t level, std::size_t mode,
                                                   std::size_t index) {
    const std::size_t dim = octree.level_dims(level)[mode], inner = octree.inner(), border = octree.border();
    const std::size_t begin = index * inner >= border ? index * inner - border : 0;
    return {begin, std::min(dim, (index + 1) * inner + border)};
}

std::array<std::size_t, 2> GlobalBases::decomposed_rows(const Octree& octree, std::size_t level, std::size_t mode,
                                                        std::size_t index) {
    const std::size_t dim = octree.level_dims(level)[mode], inner = octree.inner();
    const std::array<std::size_t, 2> in{index * inner, std::min(dim, (index + 1) * inner)};
    // A brick the level's end leaves thin (fewer than 4 borders of inner rows: the cranium's
    // z = 108 = 2 x 40 + 28 is not, a 61-slice volume's last row of 1 is) keeps all its rows.
    return in[1] - in[0] < 4 * octree.border() ? block_rows(octree, level, mode, index) : in;
}

GlobalBases GlobalBases::build(const Octree& octree, std::span<const Tensor<double>, 3> factors,
                               std::span<const std::vector<double>, 3> energies, const GlobalBasesOptions& options) {
    GlobalBases bases;
    for (std::size_t n = 0; n < 3; ++n) {
        if (factors[n].order() != 2 || factors[n].dim(0) != octree.dims()[n])
            throw InvalidArgument("global bases: factor " + std::to_string(n + 1) + " does not have " +
                                  std::to_string(octree.dims()[n]) + " rows");
        if (options.weighted && energies[n].size() != factors[n].dim(1))
            throw InvalidArgument("global bases: energies of mode " + std::to_string(n + 1) + " do not match its columns");
        bases.rank_ = std::max(bases.rank_, factors[n].dim(1));
    }
    std::array<Tensor<double>, 3> level_factor;
    for (std::size_t n = 0; n < 3; ++n) level_factor[n] = Tensor<double>::from(factors[n].view());
    bases.levels_.resize(octree.level_count());
    for (std::size_t level = 0; level < octree.level_count(); ++level) {
        for (std::size_t n = 0; n < 3; ++n) {
            if (level > 0) level_factor[n] = mipmap_rows(level_factor[n]);  // Alg. 9, line 5
            const Tensor<double>& u = level_factor[n];
            const std::size_t cols = u.dim(1);
            // The weighted factor's Frobenius norm: the damping's floor (below).
            double norm = 0;
            for (std::size_t j = 0; j < cols; ++j) {
                const double w2 = options.weighted ? std::max(0.0, energies[n][j]) : 1.0;
                for (std::size_t r = 0; r < u.dim(0); ++r) norm += w2 * u(r, j) * u(r, j);
            }
            norm = std::sqrt(norm);
            for (std::size_t i = 0; i < octree.grid(level)[n]; ++i) {
                const auto [begin, end] = block_rows(octree, level, n, i);
                const std::size_t rows = end - begin;
                Tensor<double> m(Shape{rows, cols}, uninitialized);
                for (std::size_t j = 0; j < cols; ++j) {
                    const double w = options.weighted ? std::sqrt(std::max(0.0, energies[n][j])) : 1.0;
                    for (std::size_t r = 0; r < rows; ++r) m(r, j) = w * u(begin + r, j);
                }
                // Alg. 9, line 9: the block's left singular vectors re-span its columns. With
                // inner_rows, those of its decomposed rows [a, b) only; a border row r then gets
                // m(r, :) V S^-1, the least-squares extension (m's rows [a, b) are U S V^T),
                // damped: s / (s^2 + lambda^2), so a column of tiny s does not blow up. lambda is
                // relative to the block's largest s, and to no less than kExtensionFloor of the
                // whole factor's norm: a block of empty decomposed rows (all-zero slices beside
                // a full border: s0 ~ 1e-36) extended its border rows to beyond float's range.
                std::size_t a = begin, b = end;
                if (options.inner_rows) {
                    const auto d = decomposed_rows(octree, level, n, i);
                    a = d[0], b = d[1];
                }
                Tensor<double> fit(Shape{b - a, cols}, uninitialized);
                for (std::size_t j = 0; j < cols; ++j)
                    for (std::size_t r = a; r < b; ++r) fit(r - a, j) = m(r - begin, j);
                const Svd<double> svd = tamr::svd<double>(fit.view());
                const std::size_t keep = std::min(b - a, cols);
                const double lambda = kExtensionDamping * std::max(svd.s.empty() ? 0.0 : svd.s[0], kExtensionFloor * norm);
                RowBlock block;
                block.weights.assign(svd.s.begin(), svd.s.begin() + std::ptrdiff_t(keep));
                block.first = static_cast<std::uint32_t>(begin);
                block.decomposed = {static_cast<std::uint32_t>(a - begin), static_cast<std::uint32_t>(b - begin)};
                block.basis = Tensor<float>(Shape{rows, keep}, uninitialized);
                for (std::size_t j = 0; j < keep; ++j)
                    for (std::size_t r = begin; r < end; ++r) {
                        double v = 0;
                        if (r >= a && r < b) {
                            v = svd.u(r - a, j);
                        } else if (svd.s[j] > 0) {
                            for (std::size_t c = 0; c < cols; ++c) v += m(r - begin, c) * svd.vt(j, c);
                            v *= svd.s[j] / (svd.s[j] * svd.s[j] + lambda * lambda);
                        }
                        block.basis(r - begin, j) = static_cast<float>(v);
                    }
                bases.levels_[level][n].push_back(std::move(block));
            }
        }
    }
    bases.inner_rows_ = options.inner_rows;
    bases.scaled_ = options.inner_rows;
    bases.make_decode_factors(octree);
    return bases;
}

void GlobalBases::make_decode_factors(const Octree& octree) {
    const std::size_t size = octree.brick_size();
    decode_.assign(levels_.size(), {});
    for (std::size_t level = 0; level < levels_.size(); ++level)
        for (std::size_t n = 0; n < 3; ++n) {
            const std::int64_t dim = static_cast<std::int64_t>(octree.level_dims(level)[n]);
            for (std::size_t i = 0; i < levels_[level][n].size(); ++i) {
                const RowBlock& b = levels_[level][n][i];
                const std::size_t cols = b.basis.dim(1);
                Tensor<float> f(Shape{size, cols}, uninitialized);
                const std::int64_t origin = std::int64_t(i * octree.inner()) - std::int64_t(octree.border());
                for (std::size_t s = 0; s < size; ++s) {
                    const std::int64_t c = std::clamp<std::int64_t>(origin + std::int64_t(s), 0, dim - 1);
                    const std::size_t row = static_cast<std::size_t>(c - b.first);
                    for (std::size_t j = 0; j < cols; ++j) f(s, j) = b.basis(row, j);
                }
                decode_[level][n].push_back(std::move(f));
            }
        }
}

std::size_t GlobalBases::bytes() const {
    if (coded_) return serialize().size();  // the coded length is the coder's
    std::size_t total = kHeaderBytes;
    for (const auto& level : levels_)
        for (const auto& mode : level)
            for (const RowBlock& b : mode)
                total += kBlockHeaderBytes + (quantized_ ? 2 : 4) * b.basis.numel() + (scaled() ? 2 * b.basis.dim(1) : 0);
    return total;
}

void GlobalBases::quantize(const Octree& octree) {
    quantized_ = true;
    for (auto& level : levels_)
        for (auto& mode : level)
            for (RowBlock& b : mode) {
                // Version 4 (inner rows): a column's decomposed rows and its border rows each on
                // their own power-of-two scale, so the extended border rows keep values beyond +-1.
                const std::vector<int> e = block_exponents(b, scaled());
                for (std::size_t j = 0; j < b.basis.dim(1); ++j)
                    for (std::size_t r = 0; r < b.basis.dim(0); ++r) {
                        const int x = exponent_of(b, e, r, j);
                        // A NaN would reach an undefined float-to-int16 cast in serialize.
                        if (!std::isfinite(b.basis(r, j))) throw Error("global bases: a non-finite basis value");
                        const float v = std::clamp(std::ldexp(b.basis(r, j), -x), -1.f, 1.f);
                        b.basis(r, j) = std::ldexp(std::nearbyint(v * kInt16Scale) / kInt16Scale, x);
                    }
            }
    make_decode_factors(octree);
}

void GlobalBases::quantize_coded(const Octree& octree, double step, double level_growth, double factor_scale, double coarse_cap) {
    if (!inner_rows_) throw Error("global bases: coded bases need inner-row bases");
    if (!(step > 0) || !std::isfinite(step) || !(level_growth >= 1) || !(factor_scale > 0))
        throw InvalidArgument("global bases: coded bases need a finite step > 0");
    quantized_ = coded_ = true;
    scaled_ = false;
    for (std::size_t level = 0; level < levels_.size(); ++level)
        for (auto& mode : levels_[level])
            for (RowBlock& b : mode) {
                const std::size_t rows = b.basis.dim(0), cols = b.basis.dim(1);
                if (b.weights.size() != cols) throw Error("global bases: coded bases need the weights of their build");
                const double level_step =
                    kCodedStepScale * factor_scale * coded_level_step(step, coarse_cap, level_growth, level) * std::ldexp(1.0, int(level));
                b.steps.assign(cols, 0);
                b.codes.assign(rows * cols, 0);
                for (std::size_t j = 0; j < cols; ++j) {
                    // As model 1's factor columns: 2^(-e/4), e in [0, 96] (a column of weight 0
                    // the coarsest step; 2^-24 is finer than float32 resolves a value near 1, and
                    // keeps the codes of values up to 2^5, far beyond any extension, below 2^30).
                    const double s = b.weights[j];
                    const double e = s > 0 ? std::round(-4.0 * std::log2(level_step / s)) : 0.0;
                    b.steps[j] = static_cast<std::uint8_t>(std::clamp(e, 0.0, double(kMostCodedStep)));
                    const double delta = double(factor_step(b.steps[j])), inverse = 1.0 / delta;
                    for (std::size_t r = 0; r < rows; ++r) {
                        if (!std::isfinite(b.basis(r, j))) throw Error("global bases: a non-finite basis value");
                        const double code = std::clamp(std::nearbyint(double(b.basis(r, j)) * inverse), -double(kMaxCoefficientCode),
                                                       double(kMaxCoefficientCode));
                        b.codes[r + rows * j] = static_cast<std::int32_t>(code);
                        b.basis(r, j) = static_cast<float>(code * delta);
                    }
                }
            }
    make_decode_factors(octree);
}

std::vector<unsigned char> GlobalBases::serialize() const {
    std::vector<unsigned char> out;
    if (!coded_) out.reserve(bytes());
    put(out, kMagic);
    if (inner_rows_ && !quantized_) throw Error("global bases: inner-row bases are stored quantized only (16 bits or coded)");
    put(out, coded_ ? kCodedVersion : scaled_ ? kScaledVersion : inner_rows_ ? kInnerRowsVersion : quantized_ ? kQuantizedVersion : kVersion);
    put(out, static_cast<std::uint32_t>(levels_.size()));
    put(out, static_cast<std::uint32_t>(rank_));
    for (const auto& level : levels_)
        for (const auto& mode : level)
            for (const RowBlock& b : mode) {
                put(out, b.first);
                put(out, static_cast<std::uint32_t>(b.basis.dim(0)));
                put(out, static_cast<std::uint32_t>(b.basis.dim(1)));
                put(out, coded_ ? kCoded : quantized_ ? kInt16 : kFloat32);
                if (coded_) {
                    const std::vector<unsigned char> stream = encode_columns(b.codes, b.basis.dim(0), b.steps);
                    put(out, static_cast<std::uint32_t>(stream.size()));
                    out.insert(out.end(), stream.begin(), stream.end());
                } else if (quantized_) {
                    const std::vector<int> e = block_exponents(b, scaled());
                    if (scaled())
                        for (const int x : e) put(out, static_cast<std::int8_t>(x));
                    for (std::size_t j = 0; j < b.basis.dim(1); ++j)
                        for (std::size_t r = 0; r < b.basis.dim(0); ++r)
                            put(out, static_cast<std::int16_t>(std::nearbyint(std::ldexp(b.basis(r, j), -exponent_of(b, e, r, j)) * kInt16Scale)));
                } else {
                    const std::size_t at = out.size();
                    out.resize(at + 4 * b.basis.numel());
                    std::memcpy(out.data() + at, b.basis.data(), 4 * b.basis.numel());
                }
            }
    return out;
}

GlobalBases GlobalBases::parse(std::span<const unsigned char> bytes, const Octree& octree, std::size_t rank,
                               const std::string& what) {
    std::size_t at = 0;
    const auto fail = [&](const std::string& why) { throw FormatError(what + ": " + why); };
    const auto get = [&](const char* field) {
        if (bytes.size() - at < 4) fail(std::string("truncated at ") + field);
        std::uint32_t v;
        std::memcpy(&v, bytes.data() + at, 4);
        at += 4;
        return v;
    };
    if (get("magic") != kMagic) fail("bad magic");
    const std::uint32_t version = get("version");
    if (version < kVersion || version > kCodedVersion)
        fail("unsupported version " + std::to_string(version) + " (this tamr reads 1 to 5)");
    const bool inner_rows = version >= kInnerRowsVersion;
    const std::uint32_t levels = get("level count");
    if (levels != octree.level_count())
        fail(std::to_string(levels) + " levels, the header's octree has " + std::to_string(octree.level_count()));
    const std::uint32_t stored_rank = get("rank");
    if (stored_rank != rank) fail("rank " + std::to_string(stored_rank) + ", the header says " + std::to_string(rank));
    GlobalBases bases;
    bases.rank_ = rank;
    bases.levels_.resize(levels);
    for (std::size_t level = 0; level < levels; ++level)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(level)[n]; ++i) {
                const std::string where = "level " + std::to_string(level) + " mode " + std::to_string(n + 1) + " block " + std::to_string(i);
                const auto [begin, end] = block_rows(octree, level, n, i);
                const std::uint32_t first = get("block first row"), rows = get("block rows"), cols = get("block columns");
                const std::uint32_t encoding = get(version == kVersion ? "block padding" : "block encoding");
                if (encoding != (version == kVersion ? 0 : version == kCodedVersion ? kCoded : kInt16))
                    fail(where + ": encoding " + std::to_string(encoding) + " in a version " + std::to_string(version) + " section");
                if (first != begin || rows != end - begin)
                    fail(where + ": rows [" + std::to_string(first) + ", " + std::to_string(std::size_t(first) + rows) +
                         ") instead of [" + std::to_string(begin) + ", " + std::to_string(end) + ")");
                const auto d = inner_rows ? decomposed_rows(octree, level, n, i) : std::array<std::size_t, 2>{begin, end};
                // Columns are orthonormal over the decomposed rows: at most that many.
                const std::size_t most = std::min<std::size_t>({rows, rank, d[1] - d[0]});
                if (cols < 1 || cols > most) fail(where + ": " + std::to_string(cols) + " columns, at most " + std::to_string(most));
                RowBlock b;
                b.first = first;
                b.decomposed = {static_cast<std::uint32_t>(d[0] - begin), static_cast<std::uint32_t>(d[1] - begin)};
                std::vector<int> e(2 * cols, 0);
                if (version == kScaledVersion) {
                    if (bytes.size() - at < 2 * cols) fail(where + ": truncated at the column exponents");
                    for (std::size_t j = 0; j < 2 * cols; ++j) {
                        e[j] = static_cast<std::int8_t>(bytes[at + j]);
                        if (e[j] < kMinExponent || e[j] > kMaxExponent)
                            fail(where + ": column exponent " + std::to_string(e[j]) + " outside [" + std::to_string(kMinExponent) +
                                 ", " + std::to_string(kMaxExponent) + "]");
                    }
                    at += 2 * cols;
                }
                const std::size_t count = std::size_t(rows) * cols;
                if (version == kCodedVersion) {
                    if (bytes.size() - at < 4) fail(where + ": truncated at the coded length");
                    std::uint32_t length;
                    std::memcpy(&length, bytes.data() + at, 4);
                    at += 4;
                    if (bytes.size() - at < length) fail(where + ": truncated");
                    decode_columns(bytes.subspan(at, length), rows, cols, b.codes, b.steps, what + ": " + where);
                    at += length;
                    b.basis = Tensor<float>(Shape{rows, cols}, uninitialized);
                    for (std::size_t j = 0; j < cols; ++j) {
                        const double delta = double(factor_step(b.steps[j]));
                        for (std::size_t r = 0; r < rows; ++r) b.basis(r, j) = static_cast<float>(double(b.codes[r + std::size_t(rows) * j]) * delta);
                    }
                    for (std::size_t k = 0; k < count; ++k)
                        if (!std::isfinite(b.basis.data()[k])) fail(where + ": a non-finite value");
                    bases.levels_[level][n].push_back(std::move(b));
                    continue;
                }
                const std::size_t width = version == kVersion ? 4 : 2;
                if ((bytes.size() - at) / width < count) fail(where + ": truncated");
                b.basis = Tensor<float>(Shape{rows, cols}, uninitialized);
                if (width == 4) {
                    std::memcpy(b.basis.data(), bytes.data() + at, 4 * count);
                } else {
                    for (std::size_t j = 0; j < cols; ++j)
                        for (std::size_t r = 0; r < rows; ++r) {
                            std::int16_t code;
                            std::memcpy(&code, bytes.data() + at + 2 * (j * rows + r), 2);
                            b.basis(r, j) = std::ldexp(float(code) / kInt16Scale, exponent_of(b, e, r, j));
                        }
                }
                at += width * count;
                for (std::size_t k = 0; k < count; ++k)
                    if (!std::isfinite(b.basis.data()[k])) fail(where + ": a non-finite value");
                bases.levels_[level][n].push_back(std::move(b));
            }
    if (at != bytes.size()) fail(std::to_string(bytes.size() - at) + " bytes after the last block");
    bases.quantized_ = version != kVersion;
    bases.inner_rows_ = inner_rows;
    bases.scaled_ = version == kScaledVersion;
    bases.coded_ = version == kCodedVersion;
    bases.make_decode_factors(octree);
    return bases;
}

}  // namespace tamr
