#include "tamr/store/container.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <random>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"

namespace tamr {
namespace {

ContainerHeader small_header() {
    ContainerHeader h;
    h.dims = {60, 30, 20};
    h.dtype = DType::u16;
    h.spacing = {0.5, 0.5, 2};
    h.rank = 8;
    return h;
}

// A container whose payloads are recognizable bytes; every third brick constant.
void write_small(const std::filesystem::path& path) {
    ContainerWriter w(path, small_header());
    const Octree o = small_header().octree();
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) {
        if (id % 3 == 0) {
            w.add_constant_brick(o.brick(id), float(id));
        } else {
            std::vector<unsigned char> payload(80 + id, static_cast<unsigned char>(id));  // at least a payload header
            w.add_brick(o.brick(id), payload, 8, {float(id), 0.5f});
        }
    }
    w.set_range({1, 2});
    w.finish();
}

TEST(Container, EveryFieldRoundTrips) {
    test::TempDir dir;
    write_small(dir / "a.tamr");
    EXPECT_TRUE(is_container(dir / "a.tamr"));
    EXPECT_FALSE(std::filesystem::exists(dir / "a.tamr.partial"));
    const auto r = ContainerReader::open(dir / "a.tamr");
    EXPECT_EQ(r->header().dims, small_header().dims);
    EXPECT_EQ(r->header().dtype, DType::u16);
    EXPECT_EQ(r->header().spacing[2], 2.0);
    EXPECT_EQ(r->header().range.max, 2.0);
    EXPECT_EQ(r->header().quantization, small_header().quantization);
    ASSERT_EQ(r->brick_count(), r->octree().total_bricks());
    for (std::uint64_t id = 0; id < r->brick_count(); ++id) {
        const BrickEntry& e = r->entry(id);
        EXPECT_EQ(e.brick, r->octree().brick(id));
        if (id % 3 == 0) {
            EXPECT_TRUE(e.is_constant());
            EXPECT_EQ(e.constant, float(id));
            EXPECT_THROW(r->payload(id), InvalidArgument);
        } else {
            const auto p = r->payload(id);
            ASSERT_EQ(p.size(), 80 + id);
            EXPECT_EQ(p[0], static_cast<unsigned char>(id));
            EXPECT_EQ(e.lod_errors[0], float(id));
        }
    }
    // Model 1: no bases section (model 2's are tested with the global builder).
    EXPECT_TRUE(r->bases().empty());
    EXPECT_EQ(r->global_bases(), nullptr);
}

TEST(Container, AnUnfinishedWriterLeavesNothingAndMissingBricksAreRefused) {
    test::TempDir dir;
    {
        ContainerWriter w(dir / "b.tamr", small_header());
        w.add_constant_brick(BrickId{}, 1.f);
        EXPECT_THROW(w.add_constant_brick(BrickId{}, 1.f), InvalidArgument);
        EXPECT_THROW(w.finish(), InvalidArgument);
    }
    EXPECT_TRUE(test::list_dir(dir.path()).empty());
}

TEST(Container, ABuildKilledAtAnyMomentLeavesNoFileUnderTheFinalName) {
    test::TempDir dir;
    for (int delay_ms : {0, 2, 5, 20}) {
        const pid_t child = fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            for (;;) {
                write_small(dir / "k.tamr");
                std::filesystem::remove(dir / "k.tamr");
            }
        }
        usleep(static_cast<useconds_t>(delay_ms * 1000));
        kill(child, SIGKILL);
        waitpid(child, nullptr, 0);
        for (const auto& name : test::list_dir(dir.path())) {
            if (name.find(".partial") != std::string::npos) continue;
            // A file under a final name is always complete and valid.
            EXPECT_NO_THROW(ContainerReader::open(dir / name)) << name;
        }
    }
}

TEST(Container, TruncatedFlippedAndForeignFilesAreRefusedNamingTheProblem) {
    test::TempDir dir;
    write_small(dir / "a.tamr");
    const std::string good = test::read_bytes(dir / "a.tamr");
    auto expect = [&](const std::string& bytes, const std::string& fragment) {
        test::write_bytes(dir / "bad.tamr", bytes);
        try {
            ContainerReader::open(dir / "bad.tamr");
            ADD_FAILURE() << "accepted; expected '" << fragment << "'";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    expect(good.substr(0, good.size() - 1), "truncated");
    expect(good.substr(0, 100), "too small");
    std::string header = good;
    header[100] ^= 1;
    expect(header, "header checksum");
    std::string magic = good;
    magic[0] = 'X';
    expect(magic, "bad magic");
    expect(std::string(good.size(), '\0'), "not completely written");
    // A flipped index byte: the index checksum.
    std::string index = good;
    index[good.size() - 16 - 3 - 40] ^= 0x40;
    expect(index, "index checksum");
    // A flipped payload byte is found when that payload is read.
    std::string payload = good;
    payload[512 + 3] ^= 0x01;
    test::write_bytes(dir / "p.tamr", payload);
    const auto r = ContainerReader::open(dir / "p.tamr");
    bool caught = false;
    for (std::uint64_t id = 0; id < r->brick_count(); ++id) {
        if (r->entry(id).is_constant()) continue;
        try {
            r->payload(id);
        } catch (const FormatError& e) {
            caught = true;
            EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos);
        }
    }
    EXPECT_TRUE(caught);
}

// A seeded mutation fuzzer over a valid container: truncations, flipped bytes, spliced
// ranges. Opening and reading every payload must either work or throw a tamr::Error; never
// crash (the suite runs it under ASan too). Inputs that once broke the reader are kept in
// tests/store/regressions/ and replayed first.
TEST(Container, MutatedFilesNeverCrashTheReader) {
    test::TempDir dir;
    write_small(dir / "a.tamr");
    const std::string good = test::read_bytes(dir / "a.tamr");
    std::vector<std::string> inputs;
    const std::filesystem::path regressions = std::filesystem::path(TAMR_SOURCE_DIR) / "tests/store/regressions";
    if (std::filesystem::exists(regressions))
        for (const auto& e : std::filesystem::directory_iterator(regressions)) inputs.push_back(test::read_bytes(e.path()));
    std::mt19937_64 rng(2026);
    for (int i = 0; i < 400; ++i) {
        std::string m = good;
        switch (i % 4) {
            case 0: m.resize(rng() % m.size()); break;
            case 1:
                for (int k = 0; k < 1 + int(rng() % 8); ++k) m[rng() % m.size()] ^= static_cast<char>(1 + rng() % 255);
                break;
            case 2: {
                // Header fields rewritten with the header checksum kept valid is the hard case;
                // here random bytes land anywhere, including the checksum itself.
                const std::size_t at = rng() % 512;
                m[at] = static_cast<char>(rng());
                break;
            }
            default: {
                const std::size_t a = rng() % m.size(), b = rng() % m.size(), n = rng() % 64;
                for (std::size_t k = 0; k < n && a + k < m.size() && b + k < m.size(); ++k) m[a + k] = good[b + k];
            }
        }
        inputs.push_back(std::move(m));
    }
    for (std::size_t i = 0; i < inputs.size(); ++i) {
        test::write_bytes(dir / "m.tamr", inputs[i]);
        try {
            const auto r = ContainerReader::open(dir / "m.tamr");
            for (std::uint64_t id = 0; id < r->brick_count(); ++id)
                if (!r->entry(id).is_constant()) r->payload(id);
        } catch (const Error&) {
            // refused with a message: fine
        }
    }
}

}  // namespace
}  // namespace tamr
