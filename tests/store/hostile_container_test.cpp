// Containers whose checksums are valid but whose fields were not written by tamr, and writers
// that race or are interrupted: every field is checked against the others, and no writer ever
// shares, leaves or loses a file.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "support/container_bytes.hpp"
#include "support/containers.hpp"
#include "support/planted.hpp"
#include "support/temp_dir.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/core/error.hpp"
#include "tamr/decode/brick_decoder.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/store/payload_check.hpp"

namespace tamr {
namespace {

Tensor<float> small_volume() {
    const Tensor<double> p = test::planted_tensor<double>(Shape{40, 36, 30}, {4, 4, 4}, 7);
    Tensor<float> v(p.shape());
    for (std::size_t i = 0; i < v.numel(); ++i) v.data()[i] = static_cast<float>(100 * p.data()[i]);
    return v;
}

std::shared_ptr<const ContainerReader> bricked(const test::TempDir& dir) {
    BrickedBuildOptions o;
    o.inner = 12;
    o.border = 2;
    o.rank = 6;
    return test::build_container(dir, small_volume(), o, "m1.tamr");
}

std::shared_ptr<const ContainerReader> global(const test::TempDir& dir) {
    GlobalBuildOptions o;
    o.inner = 16;
    o.border = 2;
    o.rank = 8;
    o.lod_ranks = {4, 8};
    return test::build_container(dir, small_volume(), o, "m2.tamr");
}

// Edits a copy of `file` with `edit`, re-seals its checksums and expects the reader to refuse it
// with a message holding `fragment`. The re-sealed but unedited copy must open: the edit, not
// the sealing, is what the reader refuses.
template <class Edit>
void expect_refused(const test::TempDir& dir, const std::filesystem::path& file, Edit edit, const std::string& fragment) {
    test::ContainerBytes c{test::read_bytes(file)};
    c.reseal();
    test::write_bytes(dir / "sealed.tamr", c.bytes);
    ASSERT_NO_THROW(ContainerReader::open(dir / "sealed.tamr"));
    edit(c);
    c.reseal();
    test::write_bytes(dir / "edited.tamr", c.bytes);
    try {
        ContainerReader::open(dir / "edited.tamr");
        ADD_FAILURE() << "accepted; expected '" << fragment << "'";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}

std::uint64_t first_payload_brick(test::ContainerBytes& c) {
    for (std::uint64_t id = 0; id < c.brick_count(); ++id)
        if (!c.constant(id)) return id;
    return 0;
}

using Bytes = test::ContainerBytes;

TEST(HostileContainer, NonFiniteOrUnorderedValueRangeIsRefused) {
    test::TempDir dir;
    const auto path = bricked(dir)->name();
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    for (const auto& [lo, hi] : {std::pair{nan, 1.0}, std::pair{0.0, inf}, std::pair{-inf, 0.0}, std::pair{2.0, 1.0}, std::pair{0.0, 1e300}})
        expect_refused(dir, path, [&](Bytes& c) { c.put(Bytes::kRange, lo), c.put(Bytes::kRange + 8, hi); }, "value range");
}

TEST(HostileContainer, LodRanksOutsideOneToTheRankOrNotAscendingAreRefused) {
    test::TempDir dir;
    const auto path = global(dir)->name();
    for (const std::uint32_t bad : {0u, 9u, 100000u})
        expect_refused(dir, path, [&](Bytes& c) { c.put(Bytes::kLodRanks, bad); }, "LOD rank");
    expect_refused(dir, path, [&](Bytes& c) { c.put(Bytes::kLodRanks, std::uint32_t{8}), c.put(Bytes::kLodRanks + 4, std::uint32_t{8}); },
                   "ascend");
}

TEST(HostileContainer, ModelOneWithoutBorderIsRefused) {
    test::TempDir dir;
    const auto path = bricked(dir)->name();
    expect_refused(dir, path, [](Bytes& c) { c.put(Bytes::kBorder, std::uint32_t{0}); }, "border");
}

TEST(HostileContainer, EntryRankAboveTheHeaderAndTinyPayloadsAreRefused) {
    test::TempDir dir;
    const auto path = bricked(dir)->name();
    for (const std::uint32_t bad : {0u, 7u, 100000u})
        expect_refused(dir, path, [&](Bytes& c) { c.entry_put(first_payload_brick(c), Bytes::kEntryRank, bad); },
                       "outside [1, 6]");
    expect_refused(dir, path, [](Bytes& c) { c.entry_put(first_payload_brick(c), Bytes::kEntrySize, std::uint64_t{1}); },
                   "shorter than");
}

TEST(HostileContainer, BasesThatAreNotOrthonormalAreRefused) {
    test::TempDir dir;
    const auto path = global(dir)->name();
    // The first value of the first block (after the section's 16 bytes and the block's 16).
    for (const float bad : {1e30f, 2.f, -3.f})
        expect_refused(dir, path, [&](Bytes& c) { c.put(static_cast<std::size_t>(c.get<std::uint64_t>(Bytes::kBasesOffset)) + 32, bad); },
                       "not an orthonormal basis");
}

TEST(HostileContainer, EveryBuiltBrickFitsItsEntryAndAnotherRankIsRefused) {
    test::TempDir dir;
    for (const auto& reader : {bricked(dir), global(dir)}) {
        std::size_t checked = 0;
        for (std::uint64_t id = 0; id < reader->brick_count(); ++id) {
            if (reader->entry(id).is_constant()) continue;
            EXPECT_NO_THROW(check_payload_fits_entry(*reader, id, BrickPayload::parse(reader->payload(id)))) << reader->name() << id;
            ++checked;
        }
        EXPECT_GT(checked, 0u);
        // The same payload under an index entry of a lower rank: still a valid container, but
        // its payload no longer fits the entry (once it extracted other voxels with exit 0).
        Bytes c{test::read_bytes(reader->name())};
        const std::uint64_t id = first_payload_brick(c);
        c.entry_put(id, Bytes::kEntryRank, reader->entry(id).rank - 1);
        c.reseal();
        test::write_bytes(dir / "rank.tamr", c.bytes);
        const auto edited = ContainerReader::open(dir / "rank.tamr");
        try {
            check_payload_fits_entry(*edited, id, BrickPayload::parse(edited->payload(id)));
            ADD_FAILURE() << reader->name() << ": a payload of another rank than its entry passed";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find("the index says rank"), std::string::npos) << e.what();
        }
    }
}

ContainerHeader tiny_header() {
    ContainerHeader h;
    h.dims = {20, 20, 20};
    h.rank = 4;
    return h;
}

void finish_constant(ContainerWriter& w, float value) {
    const Octree o = tiny_header().octree();
    for (std::uint64_t id = 0; id < o.total_bricks(); ++id) w.add_constant_brick(o.brick(id), value);
    w.finish();
}

TEST(ContainerWriter, TwoWritersToOneNameHaveTheirOwnTemporaryFiles) {
    test::TempDir dir;
    {
        ContainerWriter a(dir / "race.tamr", tiny_header());
        ContainerWriter b(dir / "race.tamr", tiny_header());
        // Two distinct temporary files, neither under the final name.
        const auto names = test::list_dir(dir.path());
        ASSERT_EQ(names.size(), 2u);
        EXPECT_NE(names[0], names[1]);
        for (const auto& n : names) EXPECT_EQ(n.rfind("race.tamr.partial-", 0), 0u) << n;
        finish_constant(a, 1.f);
        finish_constant(b, 2.f);
    }
    // The last rename wins, and what it left is complete.
    EXPECT_EQ(test::list_dir(dir.path()), std::vector<std::string>{"race.tamr"});
    EXPECT_EQ(ContainerReader::open(dir / "race.tamr")->entry(0).constant, 2.f);
}

TEST(ContainerWriter, SigintAndSigtermRemoveTheTemporaryFile) {
    for (const int signal : {SIGINT, SIGTERM}) {
        test::TempDir dir;
        const pid_t child = fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            // A shell starts background jobs with SIGINT ignored; the writer then leaves it so.
            ::signal(signal, SIG_DFL);
            ContainerWriter w(dir / "s.tamr", tiny_header());
            ::raise(signal);
            ::_exit(0);  // not reached: the signal ends the process
        }
        int status = 0;
        waitpid(child, &status, 0);
        EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == signal) << status;
        EXPECT_TRUE(test::list_dir(dir.path()).empty());
    }
}

TEST(ContainerWriter, AnExistingFileIsNeverOpenedAsTheTemporaryFile) {
    test::TempDir dir;
    // The old fixed name of the temporary file: a stranger's file there is left alone now.
    test::write_bytes(dir / "k.tamr.partial", "someone else's");
    {
        ContainerWriter w(dir / "k.tamr", tiny_header());
        finish_constant(w, 3.f);
    }
    EXPECT_EQ(test::read_bytes(dir / "k.tamr.partial"), "someone else's");
    EXPECT_EQ(ContainerReader::open(dir / "k.tamr")->entry(0).constant, 3.f);
}

TEST(ContainerVersions, TheIndexIsStoredCompressedAndVersionsFiveToTwoStillOpen) {
    // Version 6 (residuals in richer contexts; 5: residuals; 4: brick floors) stores the index
    // zstd-compressed as version 3 does; the same container as version 5, 4, 3, and as version 2 with its 96-byte entries as they are (the bases
    // after them move), opens with the same entries and voxels.
    test::TempDir dir;
    for (const auto& reader : {bricked(dir), global(dir)}) {
        test::ContainerBytes c{test::read_bytes(reader->name())};
        const auto count = reader->brick_count();
        EXPECT_EQ(c.get<std::uint32_t>(Bytes::kVersion), 6u);
        EXPECT_LT(c.get<std::uint64_t>(Bytes::kIndexBytes), count * Bytes::kEntryBytes / 3) << reader->name();
        ASSERT_EQ(c.brick_count(), count);
        for (const std::uint32_t version : {5u, 4u, 3u, 2u}) {
            c.put(Bytes::kVersion, version);
            c.reseal();
            if (version == 2) EXPECT_EQ(c.get<std::uint64_t>(Bytes::kIndexBytes), count * Bytes::kEntryBytes);
            test::write_bytes(dir / "old.tamr", c.bytes);
            const auto old = ContainerReader::open(dir / "old.tamr");
            for (std::uint64_t id = 0; id < count; ++id) {
                const BrickEntry &a = reader->entry(id), &b = old->entry(id);
                ASSERT_TRUE(a.brick == b.brick && a.flags == b.flags && a.rank == b.rank && a.offset == b.offset && a.size == b.size &&
                            a.constant == b.constant && a.checksum == b.checksum && a.lod_errors == b.lod_errors && a.floor == b.floor)
                    << reader->name() << ", version " << version << ", brick " << id;
            }
            const Tensor<float> expected = extract_region(*reader, ExtractRequest{}), back = extract_region(*old, ExtractRequest{});
            ASSERT_EQ(back.numel(), expected.numel());
            for (std::size_t i = 0; i < back.numel(); ++i)
                ASSERT_EQ(back.data()[i], expected.data()[i]) << reader->name() << ", version " << version << ", voxel " << i;
        }
    }
}

TEST(ContainerVersions, AFloorIsRefusedBeforeVersionFourAndWhereItIsNotFinite) {
    test::TempDir dir;
    const auto reader = bricked(dir);
    const auto path = reader->name();
    std::uint64_t coded = 0;
    while (reader->entry(coded).is_constant()) ++coded;
    const auto floored = [&](std::uint64_t id, float value, float margin) {
        return [=](Bytes& c) {
            c.entry_put(id, Bytes::kEntryFlags, c.entry_get<std::uint32_t>(id, Bytes::kEntryFlags) | BrickEntry::kFloor);
            c.entry_put(id, 44, margin);
            c.entry_put(id, 88, value);
        };
    };
    // A good floor opens, and the decoder then applies it: below value + margin, the value.
    {
        const Tensor<float> plain = decode_brick(*reader, coded, 0);
        const auto [lo, hi] = std::minmax_element(plain.data(), plain.data() + plain.numel());
        const BrickFloor floor{true, *lo - 1, (*hi - *lo) / 2 + 1};
        test::ContainerBytes c{test::read_bytes(path)};
        floored(coded, floor.value, floor.margin)(c);
        c.reseal();
        test::write_bytes(dir / "floored.tamr", c.bytes);
        const auto opened = ContainerReader::open(dir / "floored.tamr");
        EXPECT_EQ(opened->entry(coded).floor, floor);
        const Tensor<float> snapped = decode_brick(*opened, coded, 0);
        std::size_t changed = 0;
        for (std::size_t i = 0; i < plain.numel(); ++i) {
            const float expected = plain.data()[i] < floor.limit() ? floor.value : plain.data()[i];
            ASSERT_EQ(snapped.data()[i], expected) << "voxel " << i;
            changed += expected != plain.data()[i];
        }
        EXPECT_GT(changed, 0u) << "the test floor should snap some voxels";
        // The 16-bit path (the renderer's CPU upload) applies it before converting.
        const std::size_t voxels = plain.numel();
        std::vector<std::uint16_t> codes(voxels), want(voxels);
        decode_bricks(*opened, std::span(&coded, 1), 0, std::span(codes));
        const auto& range = opened->header().range;
        const float scale = float(65535.0 / (range.max - range.min));
        std::vector<float> expected(voxels);
        for (std::size_t i = 0; i < voxels; ++i) expected[i] = plain.data()[i] < floor.limit() ? floor.value : plain.data()[i];
        to_u16(expected.data(), voxels, float(range.min), scale, want.data());
        EXPECT_EQ(codes, want);
    }
    expect_refused(dir, path, [&](Bytes& c) {
        floored(coded, 0.25f, 0.5f)(c);
        c.put(Bytes::kVersion, std::uint32_t{3});
    }, "floors came with version 4");
    expect_refused(dir, path, floored(coded, 0.25f, -1.f), "bad floor");
    expect_refused(dir, path, floored(coded, std::nanf(""), 0.5f), "bad floor");
    expect_refused(dir, path, floored(coded, 0.f, INFINITY), "bad floor");
    // A constant brick (one made of the coded one: no payload) has no floor.
    expect_refused(dir, path, [&](Bytes& c) {
        c.entry_put(coded, Bytes::kEntrySize, std::uint64_t{0});
        c.entry_put(coded, Bytes::kEntryFlags, BrickEntry::kConstant | BrickEntry::kFloor);
        c.entry_put(coded, 44, 0.5f);
    }, "bad floor");
}

TEST(ContainerVersions, ACompressedIndexThatIsCorruptOrHoldsOtherEntriesIsRefused) {
    test::TempDir dir;
    const auto path = bricked(dir)->name();
    // Bytes that are no zstd frame (behind a valid index checksum).
    expect_refused(dir, path, [](Bytes& c) {
        const auto at = static_cast<std::size_t>(c.get<std::uint64_t>(Bytes::kIndexOffset));
        for (std::size_t i = 0; i < 8; ++i) c.bytes[at + i] = char(0x5a);
        c.entries_.clear();  // nothing to write back: the garbage stays
    }, "zstd");
    // A frame of one entry fewer than the octree's bricks.
    expect_refused(dir, path, [](Bytes& c) { c.entries().resize(c.entries().size() - Bytes::kEntryBytes); }, "does not hold");
}

TEST(ContainerVersions, ACompressedIndexClaimingAHugeOctreeIsRefusedWithoutAllocatingForIt) {
    // A header of 2^20 x 2^20 x 2^10 voxels (6e11 bricks) and a 17-byte zstd frame that says it
    // holds all their entries: one RLE block of 96 zeros, the last. The reader decompresses
    // entries as they arrive and checks each, so it refuses the frame (the first entry, a
    // payload of 0 bytes, or the frame's end short of its claim) instead of allocating 6e13
    // bytes for them first.
    test::TempDir dir;
    test::ContainerBytes c{test::read_bytes(bricked(dir)->name())};
    const Dims3 dims{std::size_t{1} << 20, std::size_t{1} << 20, std::size_t{1} << 10};
    const Octree huge(dims, c.get<std::uint32_t>(88), c.get<std::uint32_t>(Bytes::kBorder));
    for (std::size_t n = 0; n < 3; ++n) c.put(24 + 8 * n, std::uint64_t(dims[n]));
    c.put(100, static_cast<std::uint32_t>(huge.level_count()));
    c.put(Bytes::kBrickCount, std::uint64_t(huge.total_bricks()));
    const std::uint64_t content = huge.total_bricks() * Bytes::kEntryBytes;
    std::string frame = {'\x28', '\xb5', '\x2f', '\xfd', '\xc0', '\x38'};  // magic; 8-byte content size; 128 KiB window
    for (int i = 0; i < 8; ++i) frame += char((content >> (8 * i)) & 0xff);
    const std::uint32_t block = (96u << 3) | (1u << 1) | 1u;  // an RLE block of 96 bytes, the last
    frame += {char(block & 0xff), char((block >> 8) & 0xff), char(block >> 16), '\0'};
    c.replace_index(frame);
    c.reseal();
    test::write_bytes(dir / "huge_claim.tamr", c.bytes);
    try {
        ContainerReader::open(dir / "huge_claim.tamr");
        ADD_FAILURE() << "accepted";
    } catch (const FormatError& e) {
        const std::string why = e.what();
        EXPECT_TRUE(why.find("brick 0: payload outside") != std::string::npos || why.find("brick index is truncated") != std::string::npos)
            << why;
    }
}

TEST(ContainerVersions, AVersionOneFileStillOpensAndAVersionOneCodedOneIsRefused) {
    // Version 2 added the core step (offset 220) and coded payloads; a version-1 file has
    // neither, and decodes as before.
    test::TempDir dir;
    const auto reader = bricked(dir);
    const Tensor<float> expected = extract_region(*reader, ExtractRequest{});
    test::ContainerBytes c{test::read_bytes(dir / "m1.tamr")};
    c.entries();  // read as written (zstd), stored as version 1 does
    c.put(8, std::uint32_t{1});
    c.reseal();
    test::write_bytes(dir / "v1.tamr", c.bytes);
    const auto old = ContainerReader::open(dir / "v1.tamr");
    const Tensor<float> back = extract_region(*old, ExtractRequest{});
    ASSERT_EQ(back.numel(), expected.numel());
    for (std::size_t i = 0; i < back.numel(); ++i) ASSERT_EQ(back.data()[i], expected.data()[i]) << i;
    // A version-1 header cannot say "coded" (core kind 4).
    c.put(20, std::uint8_t{4});
    c.reseal();
    test::write_bytes(dir / "v1coded.tamr", c.bytes);
    EXPECT_THROW(ContainerReader::open(dir / "v1coded.tamr"), FormatError);
    // Nor can a version-2 header give a step to a container that is not coded.
    test::ContainerBytes d{test::read_bytes(dir / "m1.tamr")};
    d.put(220, 0.5);
    d.reseal();
    test::write_bytes(dir / "stepped.tamr", d.bytes);
    EXPECT_THROW(ContainerReader::open(dir / "stepped.tamr"), FormatError);
}

}  // namespace
}  // namespace tamr
