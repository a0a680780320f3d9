// Headerless ZFP streams named NAME_XxYxZ_floatP.zfp: decoded at their precision, or a clear error.
#include <gtest/gtest.h>
#include <zfp.h>

#include <cmath>
#include <fstream>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

// What `zfp -f -3 X Y Z -p P` writes: the bare stream, no header.
void write_stream(const std::filesystem::path& path, const Tensor<float>& v, unsigned precision, std::size_t keep_bytes = 0) {
    zfp_field* field = zfp_field_3d(const_cast<float*>(v.data()), zfp_type_float, v.dim(0), v.dim(1), v.dim(2));
    zfp_stream* stream = zfp_stream_open(nullptr);
    zfp_stream_set_precision(stream, precision);
    std::vector<unsigned char> buffer(zfp_stream_maximum_size(stream, field));
    bitstream* bits = stream_open(buffer.data(), buffer.size());
    zfp_stream_set_bit_stream(stream, bits);
    zfp_stream_rewind(stream);
    std::size_t size = zfp_compress(stream, field);
    stream_close(bits);
    zfp_stream_close(stream);
    zfp_field_free(field);
    if (keep_bytes) size = keep_bytes;
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(buffer.data()), std::streamsize(size));
}

TEST(ZfpStream, DecodesAtThePrecisionItsNameGives) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{20, 18, 12}, 2);
    const auto path = dir / "blobs_20x18x12_float16.zfp";
    write_stream(path, v, 16);
    auto source = open_volume(path.string());
    EXPECT_EQ(source->info().format, "zfp");
    ASSERT_EQ(source->dims(), (Dims3{20, 18, 12}));
    const Tensor<float> back = source->read_all();
    double worst = 0, range = 0;
    for (std::size_t i = 0; i < v.numel(); ++i) {
        worst = std::max(worst, std::abs(double(back.data()[i]) - double(v.data()[i])));
        range = std::max(range, std::abs(double(v.data()[i])));
    }
    EXPECT_LT(worst, 4e-3 * range);  // 16 bit planes
    EXPECT_GT(worst, 0.0);            // and lossy: decoded, not copied
    // The same stream read at a precision it was not written with decodes to something else.
    std::filesystem::copy_file(path, dir / "blobs_20x18x12_float8.zfp");
    const Tensor<float> wrong = open_volume((dir / "blobs_20x18x12_float8.zfp").string())->read_all();
    double off = 0;
    for (std::size_t i = 0; i < v.numel(); ++i) off = std::max(off, std::abs(double(wrong.data()[i]) - double(v.data()[i])));
    EXPECT_GT(off, 10 * worst);
}

TEST(ZfpStream, ANameWithoutDimsOrAShortStreamIsRefused) {
    test::TempDir dir;
    const Tensor<float> v = blobs_volume(Shape{16, 16, 16}, 2);
    write_stream(dir / "plain.zfp", v, 8);
    EXPECT_THROW(open_volume((dir / "plain.zfp").string()), InvalidArgument);
    write_stream(dir / "cut_16x16x16_float8.zfp", v, 8, 40);
    EXPECT_THROW(open_volume((dir / "cut_16x16x16_float8.zfp").string()), FormatError);
    EXPECT_THROW(open_volume((dir / "none_16x16x16_float8.zfp").string()), IoError);
}

TEST(ZfpStream, TheSharedBonsaiHasItsPublishedRange) {
    const std::filesystem::path path = std::filesystem::path(TAMR_SHARED_DATA) / "scivis-zfp/bonsai_256x256x256_float8.zfp";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is not here";
    auto source = open_volume(path.string());
    const ValueRange r = source->value_range();
    EXPECT_NEAR(r.min, -41.75, 0.01);  // ../shared/data/README.md
    EXPECT_NEAR(r.max, 286, 0.01);
}

}  // namespace
}  // namespace tamr
