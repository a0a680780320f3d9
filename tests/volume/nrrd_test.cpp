#include <gtest/gtest.h>

#include "tamr/config.hpp"
#if TAMR_WITH_ZLIB
#include <zlib.h>
#endif

#include <cstring>

#include "tamr/config.hpp"
#include "support/planted.hpp"
#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"

namespace tamr {
namespace {

// Samples exactly representable in every type: small integers of both signs (unsigned types
// get the absolute values), so a round trip must be bit-exact.
std::vector<float> samples_for(DType type, std::size_t count) {
    std::vector<float> v(count);
    for (std::size_t i = 0; i < count; ++i) {
        const int k = static_cast<int>((i * 37) % 120) - 60;
        v[i] = static_cast<float>(type == DType::u8 || type == DType::u16 || type == DType::u32 ? std::abs(k) : k);
        if (dtype_is_float(type)) v[i] += 0.25f;
    }
    return v;
}

void write_volume(const std::filesystem::path& p, const VolumeInfo& info, const std::vector<float>& v) {
    auto sink = create_volume(p, info);
    // Two slabs of unequal depth.
    const std::size_t slice = info.slice_voxels();
    const std::size_t first = info.dims[2] / 2;
    sink->write_slab(0, first, std::span(v).first(slice * first));
    sink->write_slab(first, info.dims[2] - first, std::span(v).subspan(slice * first));
    sink->commit();
}

TEST(Nrrd, AttachedAndDetachedRoundTripEveryTypeBitExactly) {
    test::TempDir dir;
    for (DType type : {DType::u8, DType::i8, DType::u16, DType::i16, DType::u32, DType::i32, DType::f32, DType::f64})
        for (const char* ext : {".nrrd", ".nhdr"}) {
            VolumeInfo info;
            info.dims = {7, 5, 3};
            info.dtype = type;
            info.spacing = {0.5, 0.25, 2.0};
            const auto v = samples_for(type, info.voxels());
            const auto path = dir / (std::string("v_") + std::string(dtype_name(type)) + ext);
            write_volume(path, info, v);
            auto source = open_volume(path.string());
            EXPECT_EQ(source->info().dtype, type);
            EXPECT_EQ(source->info().dims, info.dims);
            EXPECT_EQ(source->info().spacing, info.spacing);
            const Tensor<float> back = source->read_all();
            EXPECT_EQ(std::memcmp(back.data(), v.data(), v.size() * sizeof(float)), 0) << path;
        }
}

#if TAMR_WITH_ZLIB
std::string gzip(const std::string& data) {
    std::string out(compressBound(static_cast<uLong>(data.size())) + 64, '\0');
    z_stream s{};
    deflateInit2(&s, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY);  // gzip wrapper
    s.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
    s.avail_in = static_cast<uInt>(data.size());
    s.next_out = reinterpret_cast<Bytef*>(out.data());
    s.avail_out = static_cast<uInt>(out.size());
    deflate(&s, Z_FINISH);
    out.resize(s.total_out);
    deflateEnd(&s);
    return out;
}

#endif

std::string u16_samples(std::size_t count, bool big_endian) {
    std::string bytes;
    for (std::size_t i = 0; i < count; ++i) {
        const auto v = static_cast<std::uint16_t>(i * 3 + 1);
        const char lo = static_cast<char>(v & 0xff), hi = static_cast<char>(v >> 8);
        bytes += big_endian ? std::string{hi, lo} : std::string{lo, hi};
    }
    return bytes;
}

#if TAMR_WITH_ZLIB
TEST(Nrrd, GzipBigEndianSpaceDirectionsAndSlabsInAnyOrder) {
    test::TempDir dir;
    const std::string header =
        "NRRD0005\n# a comment\ntype: unsigned short\ndimension: 3\nsizes: 6 4 5\nendian: big\nencoding: gzip\n"
        "space: right-anterior-superior\nspace directions: (0,0.5,0) (0.75,0,0) (0,0,3)\nkey:=value\n\n";
    test::write_bytes(dir / "g.nrrd", header + gzip(u16_samples(6 * 4 * 5, true)));
    auto source = open_volume((dir / "g.nrrd").string());
    EXPECT_EQ(source->info().dtype, DType::u16);
    EXPECT_EQ(source->info().spacing, (std::array<double, 3>{0.5, 0.75, 3.0}));
    std::vector<float> slab(6 * 4);
    // Backwards after forwards: the gzip stream restarts.
    source->read_slab(4, 1, slab);
    EXPECT_EQ(slab[0], 4 * 24 * 3 + 1);
    source->read_slab(1, 1, slab);
    EXPECT_EQ(slab[5], (24 + 5) * 3 + 1);
    std::vector<float> box(2 * 2 * 2);
    source->read_box(Box{{1, 2, 3}, {3, 4, 5}}, box);
    EXPECT_EQ(box[7], (2 + 6 * (3 + 4 * 4)) * 3 + 1);
}

#endif

TEST(Nrrd, MalformedHeadersAndDataAreRejectedClearly) {
    test::TempDir dir;
    auto expect_error = [&](const std::string& bytes, const std::string& fragment) {
        test::write_bytes(dir / "bad.nrrd", bytes);
        try {
            open_volume((dir / "bad.nrrd").string())->read_all();
            ADD_FAILURE() << "expected an error containing '" << fragment << "'";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("bad.nrrd"), std::string::npos) << e.what();
        }
    };
    const std::string ok = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n";
    expect_error("P6 not a nrrd", "not a NRRD file");
    expect_error("NRRD0004\ntype: int64\ndimension: 3\nsizes: 2 2 2\n\n" + std::string(64, '\0'), "int64");
    expect_error("NRRD0004\ndimension: 3\nsizes: 2 2 2\n\n", "'type'");
    expect_error(ok + std::string(10, 'x'), "but dims 4x4x4 of u8");
    expect_error("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: bzip2\n\n", "bzip2");
    expect_error("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 0 4\n\n", "positive integer");
#if TAMR_WITH_ZLIB
    const std::string gz = gzip(std::string(64, 'a'));
    expect_error("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n\n" + gz.substr(0, gz.size() / 2),
                 "truncated gzip");
#else
    expect_error("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: gzip\n\n", "TAMR_WITH_ZLIB=ON");
#endif
    expect_error("NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: nowhere.raw\n\n",
                 "nowhere.raw");
}

}  // namespace
}  // namespace tamr
