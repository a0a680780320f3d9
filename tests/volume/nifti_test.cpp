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

// A NIfTI-1 single-file image: the 348-byte header (fields at their documented offsets), four
// bytes of extension flag, then the samples at vox_offset 352.
std::string nifti_file(short datatype, short bitpix, short nx, short ny, short nz, const std::string& samples,
                       float slope = 0.f, float intercept = 0.f) {
    std::string h(352, '\0');
    auto put = [&](std::size_t offset, auto value) { std::memcpy(h.data() + offset, &value, sizeof(value)); };
    put(0, std::int32_t{348});
    const short dim[8] = {3, nx, ny, nz, 1, 1, 1, 1};
    std::memcpy(h.data() + 40, dim, sizeof dim);
    put(70, datatype);
    put(72, bitpix);
    const float pixdim[8] = {1.f, 0.9f, 0.8f, 2.5f, 1.f, 1.f, 1.f, 1.f};
    std::memcpy(h.data() + 76, pixdim, sizeof pixdim);
    put(108, 352.f);
    put(112, slope);
    put(116, intercept);
    std::memcpy(h.data() + 344, "n+1\0", 4);
    return h + samples;
}

TEST(Nifti, SingleFileAndGzippedImagesAreReadWithSpacingAndScaling) {
    test::TempDir dir;
    std::string samples(2 * 24, '\0');
    for (std::size_t i = 0; i < 24; ++i) {
        const std::int16_t v = static_cast<std::int16_t>(100 - 10 * static_cast<int>(i));
        std::memcpy(samples.data() + 2 * i, &v, 2);
    }
    const std::string file = nifti_file(4, 16, 4, 3, 2, samples, 2.f, -1024.f);
    test::write_bytes(dir / "ct.nii", file);
#if TAMR_WITH_ZLIB
    gzFile gz = gzopen((dir / "ct.nii.gz").c_str(), "wb");
    gzwrite(gz, file.data(), static_cast<unsigned>(file.size()));
    gzclose(gz);
    for (const char* name : {"ct.nii", "ct.nii.gz"}) {
#else
    for (const char* name : {"ct.nii"}) {
#endif
        auto source = open_volume((dir / name).string());
        EXPECT_EQ(source->info().format, "nifti");
        EXPECT_EQ(source->info().dtype, DType::i16);
        EXPECT_EQ(source->info().dims, (Dims3{4, 3, 2}));
        EXPECT_NEAR(source->info().spacing[2], 2.5, 1e-6);
        EXPECT_EQ(source->info().slope, 2.0);
        EXPECT_EQ(source->info().intercept, -1024.0);
        const Tensor<float> v = source->read_all();
        EXPECT_EQ(v(0, 0, 0), 100.f);
        EXPECT_EQ(v(3, 2, 1), 100.f - 230.f) << name;
    }
}

TEST(Nifti, UnsupportedDatatypeAndBrokenHeadersAreRejected) {
    test::TempDir dir;
    test::write_bytes(dir / "rgb.nii", nifti_file(128, 24, 2, 2, 2, std::string(24, '\0')));
    try {
        open_volume((dir / "rgb.nii").string());
        FAIL();
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("datatype 128"), std::string::npos) << e.what();
    }
    test::write_bytes(dir / "short.nii", std::string(100, '\0'));
    EXPECT_THROW(open_volume((dir / "short.nii").string()), FormatError);
    std::string bad_magic = nifti_file(2, 8, 2, 2, 2, std::string(8, '\0'));
    bad_magic[344] = 'x';
    test::write_bytes(dir / "magic.nii", bad_magic);
    EXPECT_THROW(open_volume((dir / "magic.nii").string()), FormatError);
    test::write_bytes(dir / "cut.nii", nifti_file(2, 8, 4, 4, 4, std::string(10, '\0')));
    EXPECT_THROW(open_volume((dir / "cut.nii").string())->read_all(), FormatError);
}

}  // namespace
}  // namespace tamr
