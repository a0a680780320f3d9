#include <gtest/gtest.h>

#include "tamr/config.hpp"
#if TAMR_WITH_ZLIB
#include <zlib.h>
#endif

#include <cstring>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"

namespace tamr {
namespace {

std::string float_samples(std::size_t count) {
    std::string s(count * 4, '\0');
    for (std::size_t i = 0; i < count; ++i) {
        const float v = 0.5f * static_cast<float>(i);
        std::memcpy(s.data() + 4 * i, &v, 4);
    }
    return s;
}

TEST(MetaImage, LocalDetachedAndCompressedDataAreRead) {
    test::TempDir dir;
    const std::string header = "ObjectType = Image\nNDims = 3\nDimSize = 3 4 2\nElementSpacing = 0.5 0.5 1.25\n"
                               "ElementType = MET_FLOAT\nBinaryData = True\nBinaryDataByteOrderMSB = False\n";
    test::write_bytes(dir / "local.mha", header + "ElementDataFile = LOCAL\n" + float_samples(24));
    test::write_bytes(dir / "data.raw", float_samples(24));
    test::write_bytes(dir / "detached.mhd", header + "ElementDataFile = data.raw\n");
#if TAMR_WITH_ZLIB
    const std::string raw = float_samples(24);
    std::string packed(compressBound(96), '\0');
    uLongf packed_size = static_cast<uLongf>(packed.size());
    compress(reinterpret_cast<Bytef*>(packed.data()), &packed_size, reinterpret_cast<const Bytef*>(raw.data()), 96);
    packed.resize(packed_size);
    test::write_bytes(dir / "packed.mha", header + "CompressedData = True\nElementDataFile = LOCAL\n" + packed);
    for (const char* name : {"local.mha", "detached.mhd", "packed.mha"}) {
#else
    for (const char* name : {"local.mha", "detached.mhd"}) {
#endif
        auto source = open_volume((dir / name).string());
        EXPECT_EQ(source->info().format, "metaimage");
        EXPECT_EQ(source->info().dims, (Dims3{3, 4, 2}));
        EXPECT_EQ(source->info().spacing[2], 1.25);
        const Tensor<float> v = source->read_all();
        EXPECT_EQ(v(2, 3, 1), 0.5f * 23) << name;
    }
}

TEST(MetaImage, UnknownTypeMissingDataFileAndChannelsAreRejected) {
    test::TempDir dir;
    test::write_bytes(dir / "a.mha", "NDims = 3\nDimSize = 1 1 1\nElementType = MET_FANCY\nElementDataFile = LOCAL\n");
    EXPECT_THROW(open_volume((dir / "a.mha").string()), FormatError);
    test::write_bytes(dir / "b.mhd", "NDims = 3\nDimSize = 1 1 1\nElementType = MET_UCHAR\nElementDataFile = gone.raw\n");
    try {
        open_volume((dir / "b.mhd").string());
        FAIL();
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("gone.raw"), std::string::npos);
    }
    test::write_bytes(dir / "c.mha", "NDims = 3\nDimSize = 1 1 1\nElementType = MET_UCHAR\nElementNumberOfChannels = 3\n"
                                     "ElementDataFile = LOCAL\nabc");
    EXPECT_THROW(open_volume((dir / "c.mha").string()), FormatError);
    test::write_bytes(dir / "d.mha", "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\n");
    EXPECT_THROW(open_volume((dir / "d.mha").string()), FormatError);
}

}  // namespace
}  // namespace tamr
