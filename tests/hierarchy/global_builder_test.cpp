// Model 2: the streamed global HOOI, the mipmapped row-block bases (Alg. 9), the per-brick
// cores (Alg. 10, 11) and the LOD errors (Sec. 6.3, 7.3.3).
#include "tamr/hierarchy/global_builder.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>

#include "support/planted.hpp"
#include "support/raw_source.hpp"
#include "tamr/codec/step_quantizer.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tensor/ttm.hpp"
#include "tamr/tensor/unfolding.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {


// The 2x2x2 average of a volume (odd edges averaged alone), as the octree's level 1.
Tensor<float> downsample(const Tensor<float>& a) {
    const std::size_t x = (a.dim(0) + 1) / 2, y = (a.dim(1) + 1) / 2, z = (a.dim(2) + 1) / 2;
    Tensor<float> sum(Shape{x, y, z}), count(Shape{x, y, z});
    for (std::size_t k = 0; k < a.dim(2); ++k)
        for (std::size_t j = 0; j < a.dim(1); ++j)
            for (std::size_t i = 0; i < a.dim(0); ++i) {
                sum(i / 2, j / 2, k / 2) += a(i, j, k);
                count(i / 2, j / 2, k / 2) += 1;
            }
    for (std::size_t i = 0; i < sum.numel(); ++i) sum.data()[i] /= count.data()[i];
    return sum;
}

struct Built {
    test::TempDir dir;
    Tensor<float> volume;
    std::shared_ptr<const ContainerReader> reader;
    BuildReport report;

    Built(Tensor<float> v, GlobalBuildOptions options) : volume(std::move(v)) {
        auto source = test::raw_source(dir, volume);
        ContainerWriter writer(dir / "v.tamr", container_header(source->info(), options));
        report = build_global(*source, writer, options);
        writer.finish();
        reader = ContainerReader::open(dir / "v.tamr");
    }
};

GlobalBuildOptions small_options(const char* quant, std::size_t rank) {
    GlobalBuildOptions o;
    o.inner = 16;
    o.border = 3;
    o.rank = rank;
    o.quantization = parse_quantization_scheme(quant);
    o.lod_ranks = {2, 4, static_cast<std::uint32_t>(rank)};
    o.hooi.iterations = 3;
    o.hooi.slab = 7;  // slabs that do not divide the depth
    return o;
}

TEST(MipmapRows, AveragesPairsAndKeepsAnOddLastRow) {
    Tensor<double> u(Shape{5, 2});
    for (std::size_t j = 0; j < 2; ++j)
        for (std::size_t i = 0; i < 5; ++i) u(i, j) = double(i * i) + 10.0 * double(j);
    const Tensor<double> m = mipmap_rows(u);
    ASSERT_EQ(m.dim(0), 3u);
    EXPECT_DOUBLE_EQ(m(0, 0), 0.5);
    EXPECT_DOUBLE_EQ(m(1, 1), 10 + 6.5);
    EXPECT_DOUBLE_EQ(m(2, 0), 16.0);
}

// HOOI's update from the small side (I_n > P) equals the eigenpairs of the I_n x I_n Gram:
// the same values, the same vectors up to sign; also for a rank-deficient unfolding.
TEST(GlobalHooi, LeadingModePairsFromTheSmallSideEqualTheGramsEigenpairs) {
    for (const auto& [shape, mode] : {std::pair{Shape{50, 4, 5}, std::size_t(0)}, std::pair{Shape{4, 60, 3}, std::size_t(1)},
                                      std::pair{Shape{3, 4, 70}, std::size_t(2)}}) {
        const Tensor<double> z = test::random_tensor<double>(shape, 7 + mode);
        const std::size_t count = 6;
        const EigenPairs<double> fast = leading_mode_pairs(z, mode, count);
        const Tensor<double> g = gram<double>(z.view(), mode);
        const EigenPairs<double> slow = symmetric_eigen_top<double>(g.view(), count);
        EXPECT_LT(test::orthonormality_error(fast.vectors), 1e-12) << "mode " << mode;
        for (std::size_t j = 0; j < count; ++j) {
            EXPECT_NEAR(fast.values[j], slow.values[j], 1e-10 * slow.values[0]) << "mode " << mode << " pair " << j;
            double dot = 0;
            for (std::size_t r = 0; r < shape[mode]; ++r) dot += fast.vectors(r, j) * slow.vectors(r, j);
            EXPECT_NEAR(std::abs(dot), 1.0, 1e-8) << "mode " << mode << " pair " << j;
        }
    }
    // Every column alike: one nonzero singular value, the others zero.
    Tensor<double> flat(Shape{40, 2, 2});
    for (std::size_t i = 0; i < flat.numel(); ++i) flat.data()[i] = double(i % 40) + 1;
    const EigenPairs<double> pairs = leading_mode_pairs(flat, 0, 3);
    EXPECT_LT(test::orthonormality_error(pairs.vectors), 1e-10);
    EXPECT_NEAR(pairs.values[1], 0.0, 1e-8 * pairs.values[0]);
}

TEST(GlobalHooi, RecoversAnExactMultilinearRankVolumeFromAnySlabSize) {
    test::TempDir dir;
    const Tensor<float> v = test::planted_tensor<float>(Shape{40, 33, 29}, {5, 4, 6}, 3);
    auto source = test::raw_source(dir, v, "v.raw");
    GlobalHooiOptions o;
    o.iterations = 2;
    o.slab = 5;
    const GlobalHooiResult r = global_hooi(*source, {5, 4, 6}, o);
    ASSERT_EQ(r.fits.size(), 2u);
    EXPECT_LT(r.fits[0], 0.9);  // the random start
    for (std::size_t n = 0; n < 3; ++n) EXPECT_LT(test::orthonormality_error(r.factors[n]), 1e-10);
    // The bases span the planted subspaces: projecting keeps all of the volume.
    const Tensor<float> a = Tensor<float>::from(v.view());
    Tensor<double> ad = Tensor<double>::from(a.view());
    const std::array<TensorView<const double>, 3> m{r.factors[0].view(), r.factors[1].view(), r.factors[2].view()};
    const Tensor<double> core = multi_ttm<double>(ad.view(), m, Op::transpose);
    EXPECT_GT(tucker_fit(squared_norm<double>(ad.view()), squared_norm<double>(core.view())), 1 - 1e-4);
    // The slab size changes the summation order only.
    o.slab = 29;
    const GlobalHooiResult whole = global_hooi(*source, {5, 4, 6}, o);
    EXPECT_NEAR(whole.fits[1], r.fits[1], 1e-4);  // fit = 1 - sqrt(difference): rounding shows near 1
    EXPECT_NEAR(whole.squared_norm, squared_norm<float>(v.view()), 1e-6 * whole.squared_norm);
}

// A search's cache of global HOOI results: the same result bit for bit as global_hooi, computed
// once per key (ranks and options), again for other ranks or options; a coded model-2 build
// through it writes the bytes of one without it, and a second build computes nothing.
TEST(GlobalHooi, TheCacheGivesGlobalHooisResultOncePerRanksAndOptions) {
    test::TempDir dir;
    const Tensor<float> v = test::planted_tensor<float>(Shape{40, 33, 29}, {5, 4, 6}, 3);
    auto source = test::raw_source(dir, v, "v.raw");
    GlobalHooiOptions o;
    o.slab = 7;
    GlobalHooiCache cache;
    const GlobalHooiResult direct = global_hooi(*source, {5, 4, 6}, o);
    for (int round = 0; round < 2; ++round) {
        const GlobalHooiResult cached = cache.get(*source, {5, 4, 6}, o);
        EXPECT_EQ(cache.computed(), 1u);
        for (std::size_t n = 0; n < 3; ++n) {
            ASSERT_EQ(cached.factors[n].numel(), direct.factors[n].numel());
            EXPECT_EQ(std::memcmp(cached.factors[n].data(), direct.factors[n].data(), direct.factors[n].numel() * sizeof(double)), 0);
            EXPECT_EQ(cached.energies[n], direct.energies[n]);
        }
        EXPECT_EQ(cached.fits, direct.fits);
    }
    (void)cache.get(*source, {5, 4, 5}, o);
    EXPECT_EQ(cache.computed(), 2u);
    o.iterations = 3;
    (void)cache.get(*source, {5, 4, 6}, o);
    EXPECT_EQ(cache.computed(), 3u);

    const Tensor<float> smooth = blobs_volume(Shape{40, 36, 30}, 5);
    auto blobs = test::raw_source(dir, smooth, "b.raw");
    GlobalBuildOptions build;
    build.inner = 12;
    build.border = 2;
    build.rank = global_bases_rank(blobs->dims(), 16);
    build.lod_ranks = default_lod_ranks(build.rank);
    build.step.step = 0.01;
    GlobalHooiCache search;
    std::vector<std::string> bytes;
    for (const bool cached : {false, true, true}) {
        build.hooi_cache = cached ? &search : nullptr;
        const auto path = dir / ("g" + std::to_string(bytes.size()) + ".tamr");
        ContainerWriter w(path, container_header(blobs->info(), build));
        (void)build_global(*blobs, w, build);
        w.finish();
        std::ifstream in(path, std::ios::binary);
        bytes.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    EXPECT_EQ(search.computed(), 1u);
    EXPECT_TRUE(bytes[0] == bytes[1]);
    EXPECT_TRUE(bytes[0] == bytes[2]);
}

TEST(GlobalHooi, HosvdStartNeedsOnePassOnAnExactRankVolume) {
    // Modes 1 and 2 start from their HOSVD bases (exact here), so one Jacobi pass recovers mode 3
    // and keeps the others: the final bases hold all of the volume.
    test::TempDir dir;
    const Tensor<float> v = test::planted_tensor<float>(Shape{30, 26, 22}, {4, 5, 3}, 8);
    auto source = test::raw_source(dir, v, "v.raw");
    GlobalHooiOptions o;
    o.iterations = 1;
    o.slab = 6;
    o.init = Init::hosvd;
    std::size_t calls = 0, last_pass = 0;
    o.progress = [&](std::size_t pass, std::size_t passes, std::size_t, std::size_t) {
        ++calls;
        last_pass = pass;
        EXPECT_EQ(passes, 2u);
    };
    const GlobalHooiResult r = global_hooi(*source, {4, 5, 3}, o);
    EXPECT_EQ(calls, 2u * 4);  // two passes of four slabs
    EXPECT_EQ(last_pass, 2u);
    EXPECT_NEAR(r.squared_norm, squared_norm<float>(v.view()), 1e-6 * r.squared_norm);
    Tensor<double> ad = Tensor<double>::from(v.view());
    const std::array<TensorView<const double>, 3> m{r.factors[0].view(), r.factors[1].view(), r.factors[2].view()};
    const Tensor<double> core = multi_ttm<double>(ad.view(), m, Op::transpose);
    EXPECT_GT(tucker_fit(squared_norm<double>(ad.view()), squared_norm<double>(core.view())), 1 - 1e-4);
}

TEST(GlobalHooi, MatchesInCoreHooiOnStructuredData) {
    // Jacobi sweeps (all modes from one pass) reach the in-core Gauss-Seidel fit on data with
    // structure (on unstructured noise they stall lower: docs/decisions.md, "Global HOOI").
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{40, 36, 30}, 5);
    auto source = test::raw_source(dir, v, "v.raw");
    GlobalHooiOptions o;
    o.iterations = 8;
    const GlobalHooiResult r = global_hooi(*source, {6, 6, 6}, o);
    HooiOptions h;
    h.init = Init::hosvd;
    h.max_iterations = 20;
    const auto in_core = hooi<float>(v.view(), std::vector<std::size_t>{6, 6, 6}, h);
    EXPECT_NEAR(r.fits.back(), in_core.fits.back(), 0.002);
    for (std::size_t i = 2; i < r.fits.size(); ++i) EXPECT_GE(r.fits[i], r.fits[1]);
    EXPECT_THROW(global_hooi(*source, {6, 6, 40}, o), InvalidArgument);
    EXPECT_THROW(global_hooi(*source, {2, 2, 6}, o), InvalidArgument);  // 6 > 2 * 2
}

// Rank-8 bases of random orthonormal factors on a 100 x 70 x 37 octree (16 inner, border 3).
const Octree kBasesOctree({100, 70, 37}, 16, 3);
GlobalBases test_bases(const GlobalBasesOptions& options = {}) {
    std::array<Tensor<double>, 3> f;
    std::array<std::vector<double>, 3> e;
    for (std::size_t n = 0; n < 3; ++n) {
        f[n] = random_orthonormal<double>(kBasesOctree.dims()[n], 8, 7 + n);
        e[n] = {8, 7, 6, 5, 4, 3, 2, 1};
    }
    return GlobalBases::build(kBasesOctree, f, e, options);
}

// The rate–distortion mode's kind: columns orthonormal over each block's decomposed rows.
GlobalBases inner_row_bases() {
    GlobalBasesOptions options;
    options.inner_rows = true;
    return test_bases(options);
}

TEST(GlobalBases, RowBlocksAreOrthonormalAndCoverTheirBricksWithBorders) {
    const Octree& octree = kBasesOctree;
    const GlobalBases bases = test_bases();
    ASSERT_EQ(bases.level_count(), octree.level_count());
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) {
                const RowBlock& b = bases.block(l, n, i);
                const auto rows = GlobalBases::block_rows(octree, l, n, i);
                EXPECT_EQ(b.first, rows[0]);
                EXPECT_EQ(b.basis.dim(0), rows[1] - rows[0]);
                EXPECT_EQ(b.basis.dim(1), std::min<std::size_t>(8, rows[1] - rows[0]));
                EXPECT_LT(test::orthonormality_error(Tensor<double>::from(b.basis.view())), 1e-5);
            }
    // W = 0, 6 or 12 by position (Sec. 7.3.1): an inner block has both borders, the first none before.
    EXPECT_EQ((GlobalBases::block_rows(octree, 0, 0, 0)), (std::array<std::size_t, 2>{0, 19}));
    EXPECT_EQ((GlobalBases::block_rows(octree, 0, 0, 1)), (std::array<std::size_t, 2>{13, 35}));
    EXPECT_EQ((GlobalBases::block_rows(octree, 0, 0, 6)), (std::array<std::size_t, 2>{93, 100}));
    // Round trip, and a section that disagrees with the octree or the rank is refused.
    const auto bytes = bases.serialize();
    EXPECT_EQ(bytes.size(), bases.bytes());
    const GlobalBases back = GlobalBases::parse(bytes, octree, 8);
    EXPECT_EQ(test::max_abs_difference<float>(back.block(1, 2, 0).basis.view(), bases.block(1, 2, 0).basis.view()), 0.0);
    EXPECT_THROW(GlobalBases::parse(bytes, octree, 7), FormatError);
    EXPECT_THROW(GlobalBases::parse(bytes, Octree({100, 70, 37}, 16, 2), 8), FormatError);
    EXPECT_THROW(GlobalBases::parse(bytes, Octree({100, 70, 40}, 16, 3), 8), FormatError);
    EXPECT_THROW(GlobalBases::parse(std::span(bytes).first(bytes.size() - 4), octree, 8), FormatError);
    auto nan = bytes;
    const float bad = std::nanf("");
    std::memcpy(nan.data() + 32, &bad, 4);
    EXPECT_THROW(GlobalBases::parse(nan, octree, 8), FormatError);
}

// A row block whose decomposed rows are (nearly) empty: the global factor's rows there ~1e-38
// of the others', as float rounding left them where a 256 x 256 x 1285 stack of CTs was all air
// (32^3 bricks: the block's largest singular value 5e-36). Damped relative to that value alone,
// the border rows' least-squares extension (m V S^-1) passed float's range and the build failed
// with "a non-finite basis value"; the damping's floor, relative to the whole factor, bounds it
// (docs/decisions.md, "Model-2 border rows on their own scale").
TEST(GlobalBases, ABlockOfEmptyDecomposedRowsExtendsItsBorderRowsWithinBounds) {
    const Octree& octree = kBasesOctree;
    std::array<Tensor<double>, 3> f;
    std::array<std::vector<double>, 3> e;
    for (std::size_t n = 0; n < 3; ++n) {
        f[n] = random_orthonormal<double>(octree.dims()[n], 8, 7 + n);
        e[n] = {8, 7, 6, 5, 4, 3, 2, 1};
    }
    GlobalBasesOptions options;
    options.inner_rows = true;
    const auto rows = GlobalBases::decomposed_rows(octree, 0, 2, 1);
    for (std::size_t r = rows[0]; r < rows[1]; ++r)
        for (std::size_t j = 0; j < 8; ++j) f[2](r, j) *= 1e-38;
    GlobalBases bases = GlobalBases::build(octree, f, e, options);
    const RowBlock& block = bases.block(0, 2, 1);
    ASSERT_LT(block.weights[0], 1e-30);  // the case: the block's own s0 is nothing
    EXPECT_GT(block.decomposed[0], 0u);  // and it has border rows to extend
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i)
                for (const float v : bases.block(l, n, i).basis.values()) ASSERT_LT(std::fabs(v), 1e7) << l << " " << n << " " << i;
    GlobalBases coded = bases;
    EXPECT_NO_THROW(coded.quantize_coded(octree, 0.01, 2, 1, INFINITY));
    EXPECT_NO_THROW(bases.quantize(octree));
}

TEST(GlobalBases, SixteenBitBasesTakeHalfTheBytesAndRoundTripExactly) {
    const Octree& octree = kBasesOctree;
    const GlobalBases plain = test_bases();
    GlobalBases q = test_bases();
    q.quantize(octree);
    EXPECT_TRUE(q.quantized());
    EXPECT_FALSE(plain.quantized());
    const auto bytes = q.serialize(), plain_bytes = plain.serialize();
    EXPECT_EQ(bytes.size(), q.bytes());
    std::size_t values = 0;
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) values += plain.block(l, n, i).basis.numel();
    EXPECT_EQ(plain_bytes.size() - bytes.size(), 2 * values);  // 4 bytes a value become 2
    const GlobalBases back = GlobalBases::parse(bytes, octree, 8);
    EXPECT_TRUE(back.quantized());
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) {
                // What the writer projected onto is what the reader decodes, bit for bit...
                EXPECT_EQ(test::max_abs_difference<float>(back.block(l, n, i).basis.view(), q.block(l, n, i).basis.view()), 0.0);
                EXPECT_EQ(test::max_abs_difference<float>(back.decode_factor(l, n, i).view(), q.decode_factor(l, n, i).view()), 0.0);
                // ...within half a code of the float32 basis, and still orthonormal to 1e-4.
                EXPECT_LE(test::max_abs_difference<float>(q.block(l, n, i).basis.view(), plain.block(l, n, i).basis.view()),
                          0.5 / 32767 + 1e-7);
                EXPECT_LT(test::orthonormality_error(Tensor<double>::from(q.block(l, n, i).basis.view())), 1e-4);
            }
    // A block whose encoding disagrees with the section's version is refused.
    auto bad = bytes;
    const std::uint32_t float32 = 0;
    std::memcpy(bad.data() + 16 + 12, &float32, 4);
    EXPECT_THROW(GlobalBases::parse(bad, octree, 8), FormatError);
    auto truncated = bytes;
    truncated.pop_back();
    EXPECT_THROW(GlobalBases::parse(truncated, octree, 8), FormatError);
}

// The rate–distortion mode's bases (section version 5): each column at a step that follows its
// weight (finer for the columns holding more energy), every value a multiple of it, the codes
// entropy coded: fewer bytes than the 16-bit version 4, and what the writer projected onto is
// what the reader decodes, bit for bit.
TEST(GlobalBases, CodedBasesRoundTripExactlyWithStepsThatFollowTheirWeights) {
    const Octree& octree = kBasesOctree;
    const GlobalBases plain = inner_row_bases();
    GlobalBases sixteen = inner_row_bases();
    sixteen.quantize(octree);
    EXPECT_THROW(test_bases().quantize_coded(octree, 0.01, 2), Error);  // not inner-row bases
    std::size_t previous_bytes = 0;
    for (const double step : {0.001, 0.01}) {
        GlobalBases q = inner_row_bases();
        q.quantize_coded(octree, step, 2);
        EXPECT_TRUE(q.coded());
        const auto bytes = q.serialize();
        EXPECT_EQ(bytes.size(), q.bytes());
        EXPECT_LT(bytes.size(), sixteen.serialize().size()) << "step " << step;
        if (previous_bytes) EXPECT_LT(bytes.size(), previous_bytes) << "a coarser step, fewer bytes";
        previous_bytes = bytes.size();
        const GlobalBases back = GlobalBases::parse(bytes, octree, 8);
        EXPECT_TRUE(back.coded());
        for (std::size_t l = 0; l < octree.level_count(); ++l)
            for (std::size_t n = 0; n < 3; ++n)
                for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) {
                    const RowBlock &b = q.block(l, n, i), &p = plain.block(l, n, i);
                    EXPECT_EQ(test::max_abs_difference<float>(back.block(l, n, i).basis.view(), b.basis.view()), 0.0);
                    EXPECT_EQ(test::max_abs_difference<float>(back.decode_factor(l, n, i).view(), q.decode_factor(l, n, i).view()), 0.0);
                    EXPECT_EQ(back.block(l, n, i).steps, b.steps);
                    ASSERT_EQ(b.steps.size(), b.basis.dim(1));
                    for (std::size_t j = 0; j < b.basis.dim(1); ++j) {
                        // Weights descend (SVD order): steps never get finer along the columns.
                        if (j > 0) EXPECT_LE(b.steps[j], b.steps[j - 1]) << "level " << l << " mode " << n << " block " << i;
                        EXPECT_LE(b.steps[j], 96) << "finer than float32 resolves";
                        const double delta = factor_step(b.steps[j]);
                        ASSERT_EQ(b.codes.size(), b.basis.numel());
                        EXPECT_EQ(back.block(l, n, i).codes, b.codes);
                        for (std::size_t r = 0; r < b.basis.dim(0); ++r) {
                            EXPECT_EQ(b.basis(r, j), static_cast<float>(double(b.codes[r + b.basis.dim(0) * j]) * delta)) << "a value off its code";
                            EXPECT_LE(std::abs(double(b.basis(r, j)) - p.basis(r, j)), 0.5 * delta * (1 + 1e-5) + 1e-7);
                        }
                    }
                }
        auto truncated = bytes;
        truncated.pop_back();
        EXPECT_THROW(GlobalBases::parse(truncated, octree, 8), FormatError);
        auto corrupt = bytes;
        corrupt[16 + 16] ^= 0x40;  // the first block's coded length
        EXPECT_THROW(GlobalBases::parse(corrupt, octree, 8), FormatError);
    }
}

// Inner-row bases (section version 4): orthonormal over the decomposed rows; the border rows
// extend them by least squares and may exceed 1 (random factors: up to ~3 here), so each column
// carries a power-of-two scale for its decomposed rows and one for its border rows. A version-3
// section (one scale of 1, borders clamped) still reads.
TEST(GlobalBases, InnerRowBasesKeepTheirBorderRowsOnTheirOwnScale) {
    const Octree& octree = kBasesOctree;
    const GlobalBases plain = inner_row_bases();
    GlobalBases q = inner_row_bases();
    q.quantize(octree);
    EXPECT_TRUE(q.inner_rows() && q.scaled());
    const auto bytes = q.serialize();
    EXPECT_EQ(bytes.size(), q.bytes());
    const GlobalBases back = GlobalBases::parse(bytes, octree, 8);
    EXPECT_TRUE(back.scaled());
    double largest = 0;
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) {
                const RowBlock& p = plain.block(l, n, i);
                const RowBlock& b = q.block(l, n, i);
                EXPECT_EQ(test::max_abs_difference<float>(back.block(l, n, i).basis.view(), b.basis.view()), 0.0);
                const auto d = GlobalBases::decomposed_rows(octree, l, n, i);
                EXPECT_EQ(b.decomposed, (std::array<std::uint32_t, 2>{std::uint32_t(d[0] - b.first), std::uint32_t(d[1] - b.first)}));
                for (std::size_t j = 0; j < p.basis.dim(1); ++j) {
                    // Each group (decomposed rows, border rows) on its own scale, at most twice its
                    // largest value: within half a code of it.
                    const auto decomposed = [&](std::size_t r) { return r >= b.decomposed[0] && r < b.decomposed[1]; };
                    std::array<double, 2> most{0, 0};
                    for (std::size_t r = 0; r < p.basis.dim(0); ++r)
                        most[decomposed(r)] = std::max(most[decomposed(r)], double(std::abs(p.basis(r, j))));
                    largest = std::max(largest, most[0]);
                    for (std::size_t r = 0; r < p.basis.dim(0); ++r)
                        EXPECT_LE(std::abs(b.basis(r, j) - p.basis(r, j)), most[decomposed(r)] / 32767 + 1e-7)
                            << "level " << l << " mode " << n << " block " << i << " row " << r << " column " << j;
                }
            }
    EXPECT_GT(largest, 1.5) << "no border value beyond 1.5: the test does not test the scales";
    // A version-3 copy: no exponents, codes of 1 / 32767, values beyond 1 clamped.
    std::vector<unsigned char> v3(bytes.begin(), bytes.begin() + 16);
    const std::uint32_t three = 3;
    std::memcpy(v3.data() + 4, &three, 4);
    std::size_t at = 16;
    for (std::size_t l = 0; l < octree.level_count(); ++l)
        for (std::size_t n = 0; n < 3; ++n)
            for (std::size_t i = 0; i < octree.grid(l)[n]; ++i) {
                const RowBlock& b = q.block(l, n, i);
                v3.insert(v3.end(), bytes.begin() + at, bytes.begin() + at + 16);
                at += 16 + 2 * b.basis.dim(1) + 2 * b.basis.numel();
                for (std::size_t k = 0; k < b.basis.numel(); ++k) {
                    const auto code = static_cast<std::int16_t>(std::nearbyint(std::clamp(b.basis.data()[k], -1.f, 1.f) * 32767));
                    v3.insert(v3.end(), reinterpret_cast<const unsigned char*>(&code), reinterpret_cast<const unsigned char*>(&code) + 2);
                }
            }
    ASSERT_EQ(at, bytes.size());
    const GlobalBases old = GlobalBases::parse(v3, octree, 8);
    EXPECT_TRUE(old.inner_rows());
    EXPECT_FALSE(old.scaled());
    const RowBlock& first = q.block(0, 0, 1);
    for (std::size_t k = 0; k < first.basis.numel(); ++k)
        EXPECT_NEAR(old.block(0, 0, 1).basis.data()[k], std::clamp(first.basis.data()[k], -1.f, 1.f), 0.5 / 32767 + 1e-7);
    // An exponent outside [-16, 24] is refused.
    auto bad = bytes;
    bad[16 + 16] = static_cast<unsigned char>(std::int8_t(25));
    EXPECT_THROW(GlobalBases::parse(bad, octree, 8), FormatError);
}

TEST(GlobalBuilder, ExactRankVolumeIsReconstructedToFloatPrecisionAtEveryLevel) {
    // Global multilinear rank 6 <= R = 8; float cores: level 0 is the volume, level 1 its average
    // (mipmapped bases commute with the averaging).
    const Tensor<float> v = test::planted_tensor<float>(Shape{50, 37, 41}, {6, 5, 6}, 11);
    Built b(v, small_options("U:32 B:32", 8));
    ASSERT_EQ(b.reader->header().model, ModelType::global);
    ASSERT_NE(b.reader->global_bases(), nullptr);
    const double scale = test::max_abs_difference<float>(v.view(), Tensor<float>(v.shape()).view());
    const Tensor<float> level0 = extract_region(*b.reader, ExtractRequest{});
    EXPECT_LT(test::max_abs_difference<float>(level0.view(), v.view()), 1e-4 * scale);
    const Tensor<float> level1 = extract_region(*b.reader, ExtractRequest{1, 0, {}});
    EXPECT_LT(test::max_abs_difference<float>(level1.view(), downsample(v).view()), 1e-4 * scale);
    // The ALS fit estimate loses digits to cancellation in float near 1 (docs/decisions.md,
    // "HOOI's products"); the reconstructions above are the exact check.
    EXPECT_GT(b.report.fits.back(), 1 - 1e-3);
    // A full-rank LOD error is the float rounding only.
    for (std::uint64_t i = 0; i < b.reader->brick_count(); ++i)
        if (b.reader->entry(i).brick.level == 0) EXPECT_LT(b.reader->entry(i).lod_errors[2], 1e-3 * scale);
}

TEST(GlobalBuilder, TruncatedCoresAreOrthogonalProjections) {
    // With orthonormal row blocks, the rank-K reconstruction of a brick's region loses exactly
    // the energy of the dropped core entries: ||X - X_K||^2 = ||X||^2 - ||B_K||^2.
    const Tensor<float> v = blobs_volume(Shape{40, 40, 40}, 3);
    GlobalBuildOptions o = small_options("U:32 B:32", 10);
    Built b(v, o);
    const GlobalBases& bases = *b.reader->global_bases();
    std::array<Tensor<float>, 3> p;
    std::array<std::array<std::size_t, 2>, 3> rows;
    for (std::size_t n = 0; n < 3; ++n) {
        rows[n] = GlobalBases::block_rows(b.reader->octree(), 0, n, 1);
        p[n] = Tensor<float>::from(bases.block(0, n, 1).basis.view());
    }
    const std::array<std::size_t, 3> begin{rows[0][0], rows[1][0], rows[2][0]};
    const std::array<std::size_t, 3> extent{rows[0][1] - rows[0][0], rows[1][1] - rows[1][0], rows[2][1] - rows[2][0]};
    const Tensor<double> x = Tensor<double>::from(v.view().sub_box(begin, extent));
    for (const std::size_t k : {3u, 6u, 10u}) {
        std::array<Tensor<double>, 3> pk;
        std::array<TensorView<const double>, 3> views;
        for (std::size_t n = 0; n < 3; ++n) {
            pk[n] = Tensor<double>(Shape{extent[n], k});
            for (std::size_t j = 0; j < k; ++j)
                for (std::size_t r = 0; r < extent[n]; ++r) pk[n](r, j) = p[n](r, j);
            views[n] = pk[n].view();
        }
        const Tensor<double> core = multi_ttm<double>(x.view(), views, Op::transpose);
        const Tensor<double> back = multi_ttm<double>(core.view(), views, Op::none);
        const double lost = distance<double>(x.view(), back.view());
        EXPECT_NEAR(lost * lost, squared_norm<double>(x.view()) - squared_norm<double>(core.view()),
                    1e-6 * squared_norm<double>(x.view()));
    }
}

// The LOD error of a brick computed the direct way: decode it at rank K, interpolate it
// trilinearly to full resolution over its inner region, compare with the original.
double direct_lod_error(const ContainerReader& reader, const Tensor<float>& original, std::uint64_t node, std::size_t k) {
    const Octree& octree = reader.octree();
    const BrickId id = octree.brick(node);
    const Tensor<float> brick = decode_brick(reader, node, k);
    const std::size_t scale = std::size_t(1) << id.level;
    std::array<std::array<std::size_t, 2>, 3> fine, block;
    for (std::size_t n = 0; n < 3; ++n) {
        const std::size_t span = octree.inner() * scale;
        fine[n] = {id.position[n] * span, std::min(octree.dims()[n], (id.position[n] + 1) * span)};
        block[n] = GlobalBases::block_rows(octree, id.level, n, id.position[n]);
    }
    const auto origin = octree.stored_origin(id);
    // Per axis: the two coarse samples (as indices into the decoded brick) and the weight.
    const auto weights = [&](std::size_t n, std::size_t x) {
        const double c = (double(x) + 0.5) / double(scale) - 0.5;
        const double c0 = std::floor(c);
        const auto clamp = [&](double v) {
            return std::size_t(std::int64_t(std::clamp(v, double(block[n][0]), double(block[n][1] - 1))) - origin[n]);
        };
        return std::tuple{clamp(c0), clamp(c0 + 1), c - c0};
    };
    double sum = 0;
    std::size_t count = 0;
    for (std::size_t z = fine[2][0]; z < fine[2][1]; ++z)
        for (std::size_t y = fine[1][0]; y < fine[1][1]; ++y)
            for (std::size_t x = fine[0][0]; x < fine[0][1]; ++x) {
                const auto [x0, x1, tx] = weights(0, x);
                const auto [y0, y1, ty] = weights(1, y);
                const auto [z0, z1, tz] = weights(2, z);
                double v = 0;
                for (int c = 0; c < 8; ++c) {
                    const double w = (c & 1 ? tx : 1 - tx) * (c & 2 ? ty : 1 - ty) * (c & 4 ? tz : 1 - tz);
                    v += w * brick(c & 1 ? x1 : x0, c & 2 ? y1 : y0, c & 4 ? z1 : z0);
                }
                const double d = v - original(x, y, z);
                sum += d * d;
                ++count;
            }
    return std::sqrt(sum / double(count));
}

TEST(GlobalBuilder, LodErrorsEqualTheDirectComputationAndFallWithRank) {
    // Planted structure above the stored rank, so truncation loses something at every rank;
    // an empty corner region makes constant bricks. Quantized cores: the errors are those of
    // what is stored.
    Tensor<float> v = test::planted_tensor<float>(Shape{53, 40, 45}, {12, 12, 12}, 17);
    for (std::size_t z = 0; z < 20; ++z)
        for (std::size_t y = 0; y < 20; ++y)
            for (std::size_t x = 0; x < 20; ++x) v(x, y, z) = 0.25f;
    GlobalBuildOptions o = small_options("U:16lin B:8logs+", 8);
    o.lod_ranks = {2, 4, 6, 8};
    Built b(v, o);
    const ContainerReader& r = *b.reader;
    std::size_t constant = 0;
    for (std::uint64_t i = 0; i < r.brick_count(); ++i) {
        const BrickEntry& e = r.entry(i);
        constant += e.is_constant();
        for (std::size_t k = 0; k < o.lod_ranks.size(); ++k) {
            const double direct = direct_lod_error(r, v, i, o.lod_ranks[k]);
            EXPECT_NEAR(e.lod_errors[k], direct, 1e-4 * direct + 1e-6) << "brick " << i << " rank " << o.lod_ranks[k];
        }
        if (!e.is_constant() && e.brick.level == 0)
            for (std::size_t k = 1; k < o.lod_ranks.size(); ++k) EXPECT_LT(e.lod_errors[k], e.lod_errors[k - 1]) << "brick " << i;
    }
    EXPECT_GE(constant, 1u);
    EXPECT_EQ(b.report.constant_per_level[0], constant - (r.octree().level_count() > 1 ? b.report.constant_per_level[1] : 0));
}

TEST(GlobalBuilder, RefusesBadOptions) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{20, 20, 20}, 1);
    auto source = test::raw_source(dir, v, "v.raw");
    struct Null : BrickSink {
        void add_brick(const BrickId&, std::span<const unsigned char>, std::uint32_t, const std::array<float, kMaxLodRanks>&,
                       const BrickFloor&) override {}
        void add_constant_brick(const BrickId&, float, const std::array<float, kMaxLodRanks>&) override {}
        void set_range(const ValueRange&) override {}
        void set_bases(std::span<const unsigned char>) override {}
    } sink;
    GlobalBuildOptions o = small_options("U:16lin B:8logs+", 8);
    o.lod_ranks = {4, 2};
    EXPECT_THROW(build_global(*source, sink, o), InvalidArgument);
    o.lod_ranks = {4, 9};
    EXPECT_THROW(build_global(*source, sink, o), InvalidArgument);
    o.lod_ranks = {1, 2, 3, 4, 5, 6, 7, 8, 8};
    EXPECT_THROW(build_global(*source, sink, o), InvalidArgument);
    o.lod_ranks = {4};
    o.rank = 0;
    EXPECT_THROW(build_global(*source, sink, o), InvalidArgument);
}

TEST(GlobalContainer, BasesThatDisagreeWithTheHeaderAreRefused) {
    test::TempDir dir;
    ContainerHeader h;
    h.model = ModelType::global;
    h.dims = {40, 30, 20};
    h.inner = 16;
    h.border = 3;
    h.rank = 6;
    const Octree octree = h.octree();
    std::array<Tensor<double>, 3> f;
    std::array<std::vector<double>, 3> e;
    for (std::size_t n = 0; n < 3; ++n) {
        f[n] = random_orthonormal<double>(h.dims[n], 5, n + 1);  // rank 5, the header says 6
        e[n].assign(5, 1.0);
    }
    const auto write = [&](const GlobalBases& bases, const std::filesystem::path& path) {
        ContainerWriter w(path, h);
        w.set_bases(bases.serialize());
        for (std::uint64_t i = 0; i < octree.total_bricks(); ++i) w.add_constant_brick(octree.brick(i), 1.f);
        w.finish();
    };
    write(GlobalBases::build(octree, f, e), dir / "bad.tamr");
    EXPECT_THROW(ContainerReader::open(dir / "bad.tamr"), FormatError);
    for (std::size_t n = 0; n < 3; ++n) f[n] = random_orthonormal<double>(h.dims[n], 6, n + 1), e[n].assign(6, 1.0);
    write(GlobalBases::build(octree, f, e), dir / "good.tamr");
    EXPECT_NO_THROW(ContainerReader::open(dir / "good.tamr"));
    // Bases of another brick size.
    write(GlobalBases::build(Octree(h.dims, 8, 3), f, e), dir / "other.tamr");
    EXPECT_THROW(ContainerReader::open(dir / "other.tamr"), FormatError);
    // Model 2 without bases cannot be written.
    ContainerWriter w(dir / "none.tamr", h);
    for (std::uint64_t i = 0; i < octree.total_bricks(); ++i) w.add_constant_brick(octree.brick(i), 1.f);
    EXPECT_THROW(w.finish(), InvalidArgument);
}

}  // namespace
}  // namespace tamr
