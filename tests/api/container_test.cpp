// The reading facade: what a Container says equals what the reader underneath holds, and its
// reads equal extraction for every level, rank, box and sample type.
#include "tamr/api/container.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

#include "support/temp_dir.hpp"
#include "tamr/api/compress.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/synthetic.hpp"
#include "tamr/volume/volume_sink.hpp"

namespace tamr {
namespace {

// A procedural volume as u16 samples (x fastest), compressed with `model`.
std::filesystem::path build(const test::TempDir& dir, ModelType model, std::vector<std::uint16_t>& samples) {
    const Dims3 d{45, 38, 33};
    const Tensor<float> v = make_procedural_source(d)->read_all();
    const auto [lo, hi] = std::minmax_element(v.data(), v.data() + v.numel());
    samples.resize(v.numel());
    for (std::size_t i = 0; i < v.numel(); ++i)
        samples[i] = static_cast<std::uint16_t>(std::lround(1000 + 3000 * (v.data()[i] - *lo) / (*hi - *lo)));
    CompressOptions o;
    o.model = model;
    o.brick = 16;
    o.rank = 8;
    const auto path = dir / (model == ModelType::global ? "g.tamr" : "b.tamr");
    compress(ArrayView::contiguous(samples.data(), DType::u16, d), path, o);
    return path;
}

TEST(Container, SaysWhatItsHeaderHolds) {
    test::TempDir dir;
    std::vector<std::uint16_t> samples;
    const Container c = Container::open(build(dir, ModelType::global, samples));
    const ContainerHeader& h = c.reader().header();
    EXPECT_EQ(c.model(), ModelType::global);
    EXPECT_EQ(c.dtype(), DType::u16);
    EXPECT_EQ(c.dims(0), (Dims3{45, 38, 33}));
    EXPECT_EQ(c.levels(), c.reader().octree().level_count());
    EXPECT_GE(c.levels(), 2u);
    EXPECT_EQ(c.dims(1), (Dims3{23, 19, 17}));
    EXPECT_THROW(c.dims(c.levels()), InvalidArgument);
    EXPECT_EQ(c.value_range().min, *std::min_element(samples.begin(), samples.end()));
    EXPECT_EQ(c.value_range().max, *std::max_element(samples.begin(), samples.end()));
    EXPECT_EQ(c.rank(), 8u);
    EXPECT_EQ(c.lod_ranks(), h.lod_ranks);
    EXPECT_EQ(c.spacing(2), (std::array<double, 3>{4, 4, 4}));
    // LOD statistics from the entries, the slow way.
    for (std::size_t level = 0; level < c.levels(); ++level) {
        const auto stats = c.lod_errors(level);
        ASSERT_EQ(stats.size(), h.lod_ranks.size());
        for (std::size_t r = 0; r < stats.size(); ++r) {
            double sum = 0, max = 0;
            std::size_t n = 0;
            for (std::uint64_t i = 0; i < c.reader().brick_count(); ++i)
                if (c.reader().entry(i).brick.level == level) {
                    sum += c.reader().entry(i).lod_errors[r];
                    max = std::max<double>(max, c.reader().entry(i).lod_errors[r]);
                    ++n;
                }
            EXPECT_EQ(stats[r].rank, h.lod_ranks[r]);
            EXPECT_NEAR(stats[r].mean, sum / double(n), 1e-9 * (1 + sum));
            EXPECT_EQ(stats[r].max, max);
        }
    }
    const auto j = nlohmann::json::parse(c.info_json());
    EXPECT_EQ(j["model"], "global");
    EXPECT_EQ(j["dtype"], "u16");
    EXPECT_EQ(j["levels"].size(), c.levels());
    EXPECT_EQ(j["bytes"].get<std::uint64_t>(), c.file_bytes());
    EXPECT_FALSE(j.contains("bricks"));
    EXPECT_EQ(nlohmann::json::parse(c.info_json(true))["bricks"].size(), c.reader().brick_count());
}

// The bricks by kind agree with the index, and with tamr info --json: a coded container of the
// volume over a background of exact zeros (its edge bricks get floors).
TEST(Container, CountsItsBricksByKindAsTheIndexHoldsThem) {
    test::TempDir dir;
    std::vector<std::uint16_t> samples;
    build(dir, ModelType::bricked, samples);
    const Dims3 d{45, 38, 33};
    for (auto& v : samples) v = v < 2500 ? 0 : v;
    CompressOptions o;
    o.step = 20;
    compress(ArrayView::contiguous(samples.data(), DType::u16, d), dir / "c.tamr", o);
    const Container c = Container::open(dir / "c.tamr");
    const std::vector<LevelBricks> kinds = c.level_bricks();
    ASSERT_EQ(kinds.size(), c.levels());
    std::vector<LevelBricks> expected(c.levels());
    for (std::uint64_t i = 0; i < c.reader().brick_count(); ++i) {
        const BrickEntry& e = c.reader().entry(i);
        expected[e.brick.level].constant += e.is_constant();
        expected[e.brick.level].floored += e.floor.active;
        expected[e.brick.level].payload_bytes += e.size;
    }
    const auto j = nlohmann::json::parse(c.info_json());
    std::uint64_t floored = 0;
    for (std::size_t l = 0; l < c.levels(); ++l) {
        EXPECT_EQ(kinds[l].constant, expected[l].constant) << l;
        EXPECT_EQ(kinds[l].floored, expected[l].floored) << l;
        EXPECT_EQ(kinds[l].payload_bytes, expected[l].payload_bytes) << l;
        EXPECT_EQ(j["levels"][l]["floored_bricks"].get<std::uint64_t>(), kinds[l].floored) << l;
        EXPECT_EQ(j["levels"][l]["constant_bricks"].get<std::uint64_t>(), kinds[l].constant) << l;
        floored += kinds[l].floored;
    }
    EXPECT_GT(floored, 0u);
    const auto with_bricks = nlohmann::json::parse(c.info_json(true));
    std::uint64_t listed = 0;
    for (const auto& b : with_bricks["bricks"]) listed += b.contains("floor");
    EXPECT_EQ(listed, floored);
}

TEST(Container, ReadsEqualExtractionAtEveryLevelRankAndBoxInEveryType) {
    test::TempDir dir;
    std::vector<std::uint16_t> samples;
    for (const ModelType model : {ModelType::bricked, ModelType::global}) {
        const Container c = Container::open(build(dir, model, samples));
        for (std::size_t level = 0; level < 2; ++level)
            for (const std::size_t rank : {std::size_t{0}, std::size_t{3}}) {
                Region region;
                region.level = level;
                region.rank = rank;
                region.box = level == 0 ? Box{{3, 5, 7}, {40, 31, 30}} : Box{{0, 2, 1}, {23, 19, 9}};
                const Tensor<float> want = extract_region(c.reader(), region);
                const Tensor<float> got = c.read(region);
                ASSERT_EQ(got.shape(), want.shape());
                EXPECT_EQ(std::memcmp(got.data(), want.data(), want.numel() * sizeof(float)), 0);
                for (const DType type : {DType::u16, DType::u8, DType::f64, DType::i32}) {
                    std::vector<std::byte> bytes(want.numel() * dtype_size(type)), expected(bytes.size());
                    c.read(region, type, bytes);
                    encode_samples(std::span(want.data(), want.numel()), type, reinterpret_cast<unsigned char*>(expected.data()));
                    EXPECT_EQ(bytes, expected) << dtype_name(type);
                }
            }
        // The whole level by default.
        EXPECT_EQ(c.read().shape(), (Shape{45, 38, 33}));
    }
}

TEST(Container, BadRegionsAndBuffersAreRefused) {
    test::TempDir dir;
    std::vector<std::uint16_t> samples;
    const Container c = Container::open(build(dir, ModelType::bricked, samples));
    Region r;
    r.level = c.levels();
    EXPECT_THROW(c.read(r), InvalidArgument);
    r.level = 0;
    r.rank = 9;
    EXPECT_THROW(c.read(r), InvalidArgument);
    r.rank = 0;
    r.box = Box{{0, 0, 0}, {46, 1, 1}};
    EXPECT_THROW(c.read(r), InvalidArgument);
    r.box = Box{{4, 0, 0}, {4, 1, 1}};
    EXPECT_THROW(c.read(r), InvalidArgument);
    r.box = Box{{0, 0, 0}, {2, 2, 2}};
    std::vector<float> small(7);
    EXPECT_THROW(c.read(r, small), InvalidArgument);
    std::vector<std::byte> bytes(8);
    EXPECT_THROW(c.read(r, DType::u16, bytes), InvalidArgument);
    EXPECT_THROW(Container::open(dir / "missing.tamr"), NotFound);
    test::write_bytes(dir / "not.tamr", std::string(4096, 'x'));
    EXPECT_THROW(Container::open(dir / "not.tamr"), FormatError);
}

TEST(Container, ThreadsReadingOneContainerGetWhatOneThreadGets) {
    test::TempDir dir;
    std::vector<std::uint16_t> samples;
    const Container c = Container::open(build(dir, ModelType::global, samples), 1 << 20);
    std::vector<Region> regions(6);
    for (std::size_t i = 0; i < regions.size(); ++i) regions[i].box = Box{{i, 2 * i, 0}, {45 - i, 38, 33 - 2 * i}};
    std::vector<Tensor<float>> one;
    for (const Region& r : regions) one.push_back(c.read(r));
    std::vector<Tensor<float>> many(regions.size());
    std::vector<std::thread> threads;
    for (std::size_t i = 0; i < regions.size(); ++i) threads.emplace_back([&, i] { many[i] = c.read(regions[i]); });
    for (auto& t : threads) t.join();
    for (std::size_t i = 0; i < regions.size(); ++i)
        EXPECT_EQ(std::memcmp(one[i].data(), many[i].data(), one[i].numel() * sizeof(float)), 0) << i;
}

}  // namespace
}  // namespace tamr
