// Volume headers and names a careless or hostile user can give: every one is read as what it
// is or refused with a clear error naming the file and the field, never a crash or a hang.

#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "tamr/config.hpp"
#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"

namespace tamr {
namespace {

const std::string kNrrd4x4x4 = "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";

std::string ramp(std::size_t count) {
    std::string s(count, '\0');
    for (std::size_t i = 0; i < count; ++i) s[i] = static_cast<char>(i % 251);
    return s;
}

// open_volume(path)->read_all() throws an Error whose message holds `fragment`.
void expect_refused(const std::filesystem::path& path, const std::string& fragment) {
    try {
        open_volume(path.string())->read_all();
        ADD_FAILURE() << path << ": expected an error containing '" << fragment << "'";
    } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
}

[[maybe_unused]] void write_u8_tiff(const std::filesystem::path& path, std::size_t depth, unsigned char value) {
    VolumeInfo info;
    info.dims = {3, 2, depth};
    info.dtype = DType::u8;
    auto sink = create_volume(path, info);
    const std::vector<float> v(6 * depth, value);
    sink->write_slab(0, depth, v);
    sink->commit();
}

TEST(HostileNames, PercentAndStarInAnExistingNameAreJustCharacters) {
    test::TempDir dir;
    std::filesystem::create_directories(dir / "dir50%");
    const std::string samples = ramp(64);
    // Each name once crashed (the path was a printf format) or was taken for a TIFF pattern.
    for (const std::string name : {"scan_50%.nrrd", "x%n%n%s.nrrd", "p%%.nrrd", "dir50%/v.nrrd", "a*b.nrrd"}) {
        test::write_bytes(dir / name, kNrrd4x4x4 + "\n" + samples);
        const Tensor<float> v = open_volume((dir / name).string())->read_all();
        EXPECT_EQ(v(3, 3, 3), 63.f) << name;
        EXPECT_EQ(v(1, 2, 0), 9.f) << name;
    }
    if (!TAMR_WITH_TIFF) return;
    write_u8_tiff(dir / "x%n.tif", 2, 7);
    EXPECT_EQ(open_volume((dir / "x%n.tif").string())->read_all()(2, 1, 1), 7.f);
}

TEST(HostileNames, AMissingNameWithPercentOrStarIsNoSuchFileNotAPattern) {
    test::TempDir dir;
    if (TAMR_WITH_TIFF) write_u8_tiff(dir / "s_0.tif", 1, 1);
    for (const std::string name : {"s_%d.tif", "s_*.tif", "s_%n.tif"}) expect_refused(dir / name, "no such file");
}

#if TAMR_WITH_TIFF
TEST(HostileNames, StackPatternsAreExplicitAndParsedNotFormatted) {
    test::TempDir dir;
    for (std::size_t z = 0; z < 3; ++z) {
        write_u8_tiff(dir / ("slice_00" + std::to_string(z) + ".tif"), 1, static_cast<unsigned char>(10 + z));
        write_u8_tiff(dir / ("50%_" + std::to_string(z + 1) + ".tif"), 1, static_cast<unsigned char>(20 + z));
    }
    for (const std::string pattern : {"stack:" + (dir / "slice_%03d.tif").string(), "stack:" + (dir / "slice_*.tif").string()}) {
        const Tensor<float> v = open_volume(pattern)->read_all();
        ASSERT_EQ(v.shape(), (Shape{3, 2, 3})) << pattern;
        EXPECT_EQ(v(0, 0, 0), 10.f);
        EXPECT_EQ(v(2, 1, 2), 12.f);
    }
    // "%%" is a literal '%'; numbering from 1 when there is no 0.
    const Tensor<float> literal = open_volume("stack:" + (dir / "50%%_%d.tif").string())->read_all();
    ASSERT_EQ(literal.shape(), (Shape{3, 2, 3}));
    EXPECT_EQ(literal(1, 1, 2), 22.f);
    for (const std::string bad : {"%n", "%s", "%d_%d", "%0d", "%10d", "%"}) {
        try {
            open_volume("stack:" + (dir / ("slice_" + bad + ".tif")).string());
            ADD_FAILURE() << bad << " was accepted";
        } catch (const InvalidArgument& e) {
            EXPECT_NE(std::string(e.what()).find("%d or %0Nd"), std::string::npos) << e.what();
        }
    }
    EXPECT_THROW(open_volume("stack:" + (dir / "none_*.tif").string()), NotFound);
}

#endif

TEST(HostileHeaders, NrrdSkipsAreBoundedByTheFileAndMustBeIntegers) {
    test::TempDir dir;
    const std::string samples = ramp(64);
    // Once a hang: a billion lines to skip in a file of a few.
    test::write_bytes(dir / "lines.nrrd", kNrrd4x4x4 + "line skip: 1000000000000\n\n" + samples);
    expect_refused(dir / "lines.nrrd", "'line skip' has '1000000000000', expected an integer from 0 to");
    test::write_bytes(dir / "fewer.nrrd", kNrrd4x4x4 + "line skip: 3\n\nabc\n");
    expect_refused(dir / "fewer.nrrd", "passes the end");
    // Once "stoll".
    test::write_bytes(dir / "word.nrrd", kNrrd4x4x4 + "byte skip: many\n\n" + samples);
    expect_refused(dir / "word.nrrd", "'byte skip' has 'many', expected an integer");
    test::write_bytes(dir / "word2.nrrd", kNrrd4x4x4 + "line skip: 2x\n\n" + samples);
    expect_refused(dir / "word2.nrrd", "'line skip' has '2x'");
    test::write_bytes(dir / "far.nrrd", kNrrd4x4x4 + "byte skip: 99999999999\n\n" + samples);
    expect_refused(dir / "far.nrrd", "'byte skip' has '99999999999'");
    // A valid line skip still reads the samples after the skipped lines.
    test::write_bytes(dir / "ok.nrrd", kNrrd4x4x4 + "line skip: 2\n\nfirst\nsecond\n" + samples);
    EXPECT_EQ(open_volume((dir / "ok.nrrd").string())->read_all()(3, 3, 3), 63.f);
}

TEST(HostileHeaders, MetaImageHeaderSizeMustBeAnIntegerWithinTheFile) {
    test::TempDir dir;
    const std::string head = "NDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\n";
    test::write_bytes(dir / "word.mha", head + "HeaderSize = lots\nElementDataFile = LOCAL\n" + ramp(64));
    expect_refused(dir / "word.mha", "'HeaderSize' has 'lots', expected an integer");
    test::write_bytes(dir / "far.mha", head + "HeaderSize = 1000000000000\nElementDataFile = LOCAL\n" + ramp(64));
    expect_refused(dir / "far.mha", "'HeaderSize' has '1000000000000'");
    test::write_bytes(dir / "ok.mha", head + "HeaderSize = 2\nElementDataFile = LOCAL\n" + "xx" + ramp(64));
    EXPECT_EQ(open_volume((dir / "ok.mha").string())->read_all()(3, 3, 3), 63.f);
}

// A 2x2x2 u8 NIfTI-1 header with the given vox_offset and magic.
std::string nifti_header(float vox_offset, const char* magic, float pixdim_x = 1.f, float slope = 0.f) {
    std::string h(348, '\0');
    auto put = [&](std::size_t offset, auto value) { std::memcpy(h.data() + offset, &value, sizeof(value)); };
    put(0, std::int32_t{348});
    const short dim[8] = {3, 2, 2, 2, 1, 1, 1, 1};
    std::memcpy(h.data() + 40, dim, sizeof dim);
    put(70, short{2});
    put(72, short{8});
    const float pixdim[8] = {1.f, pixdim_x, 1.f, 1.f, 1.f, 1.f, 1.f, 1.f};
    std::memcpy(h.data() + 76, pixdim, sizeof pixdim);
    put(108, vox_offset);
    put(112, slope);
    std::memcpy(h.data() + 344, magic, 4);
    return h;
}

TEST(HostileHeaders, NiftiVoxOffsetMustBeAWholeByteCountInsideTheFile) {
    test::TempDir dir;
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    const std::string samples = "\1\2\3\4\5\6\7\10";
    for (const float bad : {inf, -inf, nan, 1e30f, 352.5f, 100.f, 400.f}) {
        test::write_bytes(dir / "v.nii", nifti_header(bad, "n+1\0") + std::string(4, '\0') + samples);
        expect_refused(dir / "v.nii", "vox_offset");
        // The .hdr/.img pair: the offset is into the .img.
        test::write_bytes(dir / "p.hdr", nifti_header(bad == 100.f ? -1.f : bad, "ni1\0"));
        test::write_bytes(dir / "p.img", samples);
        expect_refused(dir / "p.hdr", "vox_offset");
    }
    test::write_bytes(dir / "ok.nii", nifti_header(352.f, "n+1\0") + std::string(4, '\0') + samples);
    EXPECT_EQ(open_volume((dir / "ok.nii").string())->read_all()(1, 1, 1), 8.f);
    test::write_bytes(dir / "ok.hdr", nifti_header(0.f, "ni1\0"));
    test::write_bytes(dir / "ok.img", samples);
    EXPECT_EQ(open_volume((dir / "ok.hdr").string())->read_all()(1, 0, 1), 6.f);
}

TEST(HostileHeaders, NiftiNonFiniteSpacingAndScalingAreRefused) {
    test::TempDir dir;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const std::string samples(8, '\1');
    test::write_bytes(dir / "s.nii", nifti_header(352.f, "n+1\0", nan) + std::string(4, '\0') + samples);
    expect_refused(dir / "s.nii", "pixdim[1]");
    test::write_bytes(dir / "k.nii", nifti_header(352.f, "n+1\0", 1.f, nan) + std::string(4, '\0') + samples);
    expect_refused(dir / "k.nii", "scl_slope");
}

}  // namespace
}  // namespace tamr
