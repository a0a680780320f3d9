#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr {
namespace {

// A volume whose value encodes its position, so any misplaced voxel shows.
Tensor<float> coded_volume(const Dims3& d) {
    Tensor<float> v(Shape{d[0], d[1], d[2]});
    for (std::size_t z = 0; z < d[2]; ++z)
        for (std::size_t y = 0; y < d[1]; ++y)
            for (std::size_t x = 0; x < d[0]; ++x) v(x, y, z) = static_cast<float>(x + 100 * y + 10000 * z);
    return v;
}

OpenOptions raw_options(const Dims3& d, DType t) {
    OpenOptions o;
    o.dims = d;
    o.dtype = t;
    return o;
}

TEST(VolumeSource, SlabsAndBoxesAtOddOffsetsMatchTheVolume) {
    test::TempDir dir;
    const Dims3 d{13, 11, 9};
    const Tensor<float> v = coded_volume(d);
    write_raw(dir / "v.raw", v.view(), DType::i32);
    auto source = open_volume((dir / "v.raw").string(), raw_options(d, DType::i32));
    EXPECT_EQ(source->info().dims, d);
    EXPECT_EQ(source->info().format, "raw");
    std::vector<float> slab(13 * 11 * 3);
    source->read_slab(5, 3, slab);
    for (std::size_t k = 0; k < 3; ++k) EXPECT_EQ(slab[13 * 11 * k + 4 + 13 * 7], v(4, 7, 5 + k));
    const Box box{{3, 2, 1}, {10, 7, 8}};
    std::vector<float> b(box.voxels());
    source->read_box(box, b);
    for (std::size_t z = 0; z < 7; ++z)
        for (std::size_t y = 0; y < 5; ++y)
            for (std::size_t x = 0; x < 7; ++x) ASSERT_EQ(b[x + 7 * (y + 5 * z)], v(3 + x, 2 + y, 1 + z));
    const ValueRange r = source->value_range();
    EXPECT_EQ(r.min, 0);
    EXPECT_EQ(r.max, 12 + 1000 + 80000);
    // Parts of the z range (a distributed build's shares) combine to the whole range.
    const ValueRange low = source->scan_range(0, 4), high = source->scan_range(4, 9);
    EXPECT_EQ(low.min, 0);
    EXPECT_EQ(low.max, 12 + 1000 + 30000);
    EXPECT_EQ(high.min, 40000);
    EXPECT_EQ(high.max, r.max);
    const ValueRange none = source->scan_range(3, 3);
    EXPECT_GT(none.min, none.max);  // neutral for a min/max over parts
    EXPECT_THROW(source->scan_range(2, 10), InvalidArgument);
    EXPECT_THROW(source->read_slab(8, 2, slab), InvalidArgument);
    EXPECT_THROW(source->read_box(Box{{0, 0, 0}, {14, 1, 1}}, b), InvalidArgument);
}

TEST(VolumeSource, BigEndianRawAndHeaderSkipAreDecoded) {
    test::TempDir dir;
    // Two u16 samples 0x0102 and 0xA0B0 stored big endian after a 3-byte header.
    test::write_bytes(dir / "be.raw", std::string("HDR\x01\x02\xA0\xB0", 7));
    OpenOptions o = raw_options({2, 1, 1}, DType::u16);
    o.header_bytes = 3;
    o.big_endian = true;
    const Tensor<float> v = open_volume((dir / "be.raw").string(), o)->read_all();
    EXPECT_EQ(v(0, 0, 0), 0x0102);
    EXPECT_EQ(v(1, 0, 0), 0xA0B0);
}

TEST(VolumeSource, NonFiniteSamplesAreRejectedWithTheirPositionUnlessAccepted) {
    test::TempDir dir;
    Tensor<float> v(Shape{4, 3, 2});
    v(2, 1, 1) = std::numeric_limits<float>::quiet_NaN();
    v(3, 2, 1) = std::numeric_limits<float>::infinity();
    write_raw(dir / "nan.raw", v.view(), DType::f32);
    const std::string path = (dir / "nan.raw").string();
    try {
        open_volume(path, raw_options({4, 3, 2}, DType::f32))->read_all();
        FAIL() << "expected FormatError";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("NaN at voxel (2, 1, 1)"), std::string::npos) << e.what();
    }
    OpenOptions zero = raw_options({4, 3, 2}, DType::f32);
    zero.nonfinite = NonFinite::zero;
    const Tensor<float> z = open_volume(path, zero)->read_all();
    EXPECT_EQ(z(2, 1, 1), 0.f);
    EXPECT_EQ(z(3, 2, 1), 0.f);
    OpenOptions clamp = raw_options({4, 3, 2}, DType::f32);
    clamp.nonfinite = NonFinite::clamp;
    const Tensor<float> c = open_volume(path, clamp)->read_all();
    // +Inf becomes the largest finite sample (not FLT_MAX, which no arithmetic survives).
    float finite_max = -std::numeric_limits<float>::infinity();
    for (float x : v.values())
        if (std::isfinite(x)) finite_max = std::max(finite_max, x);
    EXPECT_EQ(c(3, 2, 1), finite_max);
}

TEST(VolumeSource, RawNeedsDimsAndTypeAndAMatchingSize) {
    test::TempDir dir;
    test::write_bytes(dir / "x.raw", std::string(10, '\0'));
    EXPECT_THROW(open_volume((dir / "x.raw").string()), InvalidArgument);
    try {
        open_volume((dir / "x.raw").string(), raw_options({3, 3, 1}, DType::u8));
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("has 10 bytes"), std::string::npos) << e.what();
    }
    EXPECT_THROW(open_volume((dir / "missing.raw").string(), raw_options({1, 1, 1}, DType::u8)), NotFound);
    EXPECT_THROW(open_volume((dir / "x.raw").string(), raw_options({0, 3, 1}, DType::u8)), InvalidArgument);
    // Dims whose byte count overflows 64 bits.
    const std::size_t huge = std::size_t{1} << 40;
    EXPECT_THROW(open_volume((dir / "x.raw").string(), raw_options({huge, huge, 2}, DType::u8)), InvalidArgument);
}

TEST(VolumeSink, SlabsMustComeInOrderAndNothingIsLeftWithoutCommit) {
    test::TempDir dir;
    VolumeInfo info;
    info.dims = {3, 2, 4};
    info.dtype = DType::u8;
    std::vector<float> slab(3 * 2 * 2, 1.f);
    {
        auto sink = create_volume(dir / "out.raw", info);
        sink->write_slab(0, 2, slab);
        EXPECT_THROW(sink->write_slab(3, 1, slab), InvalidArgument);
        EXPECT_THROW(sink->commit(), InvalidArgument);  // only 2 of 4 slices
    }
    EXPECT_TRUE(test::list_dir(dir.path()).empty()) << "a failed write left files behind";
    auto sink = create_volume(dir / "out.raw", info);
    sink->write_slab(0, 2, slab);
    sink->write_slab(2, 2, slab);
    sink->commit();
    EXPECT_EQ(test::list_dir(dir.path()), std::vector<std::string>{"out.raw"});
    EXPECT_THROW(create_volume(dir / "out.xyz", info), InvalidArgument);
}

}  // namespace
}  // namespace tamr
