// TIFF volumes: the multi-page writer and reader, stacks of single-page files, and the files
// they must refuse. Files other than the writer's are made here with libtiff directly.

#include <gtest/gtest.h>
#include <tiffio.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "../../src/volume/formats.hpp"
#include "support/temp_dir.hpp"
#include "support/volume_checks.hpp"
#include "tamr/core/error.hpp"

namespace tamr {
namespace {

using test::TempDir;

constexpr DType every_dtype[] = {DType::u8, DType::i8, DType::u16, DType::i16, DType::u32, DType::i32, DType::f32, DType::f64};

// Samples that `type` holds exactly and float holds exactly, extremes first: integers uniform
// over the type's range (multiples of 256 for 32-bit types, which float holds exactly), floats
// with signed zero, a subnormal and values near the top of the range.
std::vector<float> exact_samples(DType type, std::size_t count, std::uint64_t seed) {
    std::mt19937_64 engine(seed);
    std::vector<float> samples(count);
    if (dtype_is_float(type)) {
        std::normal_distribution<float> normal(0.f, 1000.f);
        for (auto& s : samples) s = normal(engine);
        const float special[] = {-0.0f, 1.5e-40f, 3.0e38f, -3.0e38f, 1.0f / 3.0f};
        std::copy(std::begin(special), std::end(special), samples.begin());
        return samples;
    }
    const bool wide = dtype_size(type) == 4;
    const double step = wide ? 256.0 : 1.0;
    const double lowest = dtype_lowest(type), highest = std::floor(dtype_highest(type) / step) * step;
    std::uniform_int_distribution<std::int64_t> uniform(static_cast<std::int64_t>(lowest / step),
                                                        static_cast<std::int64_t>(highest / step));
    for (auto& s : samples) s = static_cast<float>(static_cast<double>(uniform(engine)) * step);
    samples[0] = static_cast<float>(lowest);
    samples[1] = static_cast<float>(highest);
    return samples;
}


using test::crop;
using test::expect_bits_equal;

void write_volume(const std::filesystem::path& path, const VolumeInfo& info, const std::vector<float>& samples) {
    auto sink = detail::create_tiff(path, info);
    // Two slabs of different depth, as a converter streaming slabs would write them.
    const std::size_t first = 1, slice = info.slice_voxels();
    sink->write_slab(0, first, std::span(samples).first(slice * first));
    sink->write_slab(first, info.dims[2] - first, std::span(samples).subspan(slice * first));
    sink->commit();
}

// One page written with libtiff directly: strips (tile == 0) or square tiles.
struct TestPage {
    std::uint32_t width = 7;
    std::uint32_t height = 5;
    std::uint16_t bits = 16;
    std::uint16_t sample_format = SAMPLEFORMAT_UINT;
    std::uint16_t samples_per_pixel = 1;
    std::uint32_t rows_per_strip = 2;
    std::uint32_t tile = 0;
    std::uint16_t compression = COMPRESSION_NONE;
    std::uint32_t subfile_type = FILETYPE_PAGE;
    std::vector<unsigned char> bytes{};  // width * height * samples_per_pixel samples, host order; empty: zeros
};

// Writes `pages` to `path`; mode "w" for the host's byte order, "wb" for big endian.
void write_test_tiff(const std::filesystem::path& path, const std::vector<TestPage>& pages, const char* mode = "w") {
    TIFF* tif = TIFFOpen(path.c_str(), mode);
    ASSERT_NE(tif, nullptr) << path;
    for (const TestPage& page : pages) {
        const std::size_t pixel = page.samples_per_pixel * std::max<std::size_t>(page.bits / 8, 1);
        const std::size_t row = page.bits < 8 ? (page.width * page.bits + 7) / 8 : page.width * pixel;
        std::vector<unsigned char> bytes = page.bytes;
        bytes.resize(row * page.height);
        TIFFSetField(tif, TIFFTAG_SUBFILETYPE, page.subfile_type);
        TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, page.width);
        TIFFSetField(tif, TIFFTAG_IMAGELENGTH, page.height);
        TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, page.bits);
        TIFFSetField(tif, TIFFTAG_SAMPLEFORMAT, page.sample_format);
        TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, page.samples_per_pixel);
        TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, page.samples_per_pixel == 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK);
        TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
        TIFFSetField(tif, TIFFTAG_COMPRESSION, page.compression);
        if (page.tile == 0) {
            TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, page.rows_per_strip);
            for (std::uint32_t y = 0, strip = 0; y < page.height; y += page.rows_per_strip, ++strip) {
                const std::size_t rows = std::min(page.rows_per_strip, page.height - y);
                ASSERT_GE(TIFFWriteEncodedStrip(tif, strip, bytes.data() + y * row, static_cast<tmsize_t>(rows * row)), 0);
            }
        } else {
            TIFFSetField(tif, TIFFTAG_TILEWIDTH, page.tile);
            TIFFSetField(tif, TIFFTAG_TILELENGTH, page.tile);
            std::vector<unsigned char> tile(std::size_t{page.tile} * page.tile * pixel);
            for (std::uint32_t ty = 0; ty < page.height; ty += page.tile)
                for (std::uint32_t tx = 0; tx < page.width; tx += page.tile) {
                    std::fill(tile.begin(), tile.end(), 0);
                    for (std::uint32_t y = ty; y < std::min(ty + page.tile, page.height); ++y) {
                        const std::size_t columns = std::min(page.tile, page.width - tx);
                        std::memcpy(tile.data() + (y - ty) * page.tile * pixel, bytes.data() + y * row + tx * pixel,
                                    columns * pixel);
                    }
                    ASSERT_GE(TIFFWriteTile(tif, tile.data(), tx, ty, 0, 0), 0);
                }
        }
        ASSERT_TRUE(TIFFWriteDirectory(tif));
    }
    TIFFClose(tif);
}

// u16 samples of a 7 x 5 page whose values say where they are: 1000 z + 10 y + x.
std::vector<unsigned char> u16_page_bytes(std::uint32_t width, std::uint32_t height, std::size_t z) {
    std::vector<unsigned char> bytes(std::size_t{width} * height * 2);
    for (std::uint32_t y = 0; y < height; ++y)
        for (std::uint32_t x = 0; x < width; ++x) {
            const auto value = static_cast<std::uint16_t>(1000 * z + 10 * y + x);
            std::memcpy(bytes.data() + 2 * (x + std::size_t{width} * y), &value, 2);
        }
    return bytes;
}

std::vector<float> u16_volume(std::uint32_t width, std::uint32_t height, std::size_t depth) {
    std::vector<float> volume;
    for (std::size_t z = 0; z < depth; ++z)
        for (std::uint32_t y = 0; y < height; ++y)
            for (std::uint32_t x = 0; x < width; ++x) volume.push_back(static_cast<float>(1000 * z + 10 * y + x));
    return volume;
}

// Reads everything, slabs in backward order and boxes at odd offsets, and compares with `want`.
void expect_reads_match(VolumeSource& source, const std::vector<float>& want, const std::string& what) {
    const Dims3 dims = source.dims();
    const Tensor<float> all = source.read_all();
    expect_bits_equal(all.values(), want, what + " read_all");
    const std::size_t slice = source.info().slice_voxels();
    for (std::size_t z0 = dims[2]; z0-- > 0;) {
        const std::size_t depth = std::min<std::size_t>(2, dims[2] - z0);
        std::vector<float> slab(slice * depth);
        source.read_slab(z0, depth, slab);
        expect_bits_equal(slab, std::span(want).subspan(slice * z0, slice * depth), what + " slab z " + std::to_string(z0));
    }
    for (const Box& box : {Box{{1, 1, 1}, {dims[0] - 1, dims[1], dims[2]}}, Box{{dims[0] / 2, 3, 0}, {dims[0] / 2 + 1, 4, 1}},
                           Box{{0, 0, dims[2] - 1}, {dims[0], dims[1], dims[2]}}}) {
        std::vector<float> got(box.voxels());
        source.read_box(box, got);
        expect_bits_equal(got, crop(want, dims, box),
                          what + " box at (" + std::to_string(box.begin[0]) + "," + std::to_string(box.begin[1]) + "," +
                              std::to_string(box.begin[2]) + ")");
    }
}

TEST(Tiff, EveryDtypeRoundTripsBitExactlyThroughSlabsAndBoxes) {
    TempDir dir;
    for (DType type : every_dtype) {
        SCOPED_TRACE(std::string(dtype_name(type)));
        VolumeInfo info;
        info.dims = {7, 5, 3};
        info.dtype = type;
        info.spacing = {0.5, 0.25, 1.0};
        const std::vector<float> samples = exact_samples(type, info.voxels(), 17 + static_cast<std::uint64_t>(type));
        const auto path = dir / (std::string(dtype_name(type)) + ".tif");
        write_volume(path, info, samples);

        auto source = detail::open_tiff(path, {});
        EXPECT_EQ(source->dims(), info.dims);
        EXPECT_EQ(source->info().dtype, type);
        EXPECT_EQ(source->info().format, "tiff");
        EXPECT_DOUBLE_EQ(source->info().spacing[0], 0.5);
        EXPECT_DOUBLE_EQ(source->info().spacing[1], 0.25);
        EXPECT_DOUBLE_EQ(source->info().spacing[2], 1.0);
        expect_reads_match(*source, samples, std::string(dtype_name(type)));
    }
}

TEST(Tiff, SinkWritesOneUncompressedPagePerSliceInTheSampleFormatOfItsDtype) {
    TempDir dir;
    const std::pair<DType, std::pair<int, int>> expected[] = {
        {DType::u8, {8, SAMPLEFORMAT_UINT}},    {DType::i8, {8, SAMPLEFORMAT_INT}},
        {DType::u16, {16, SAMPLEFORMAT_UINT}},  {DType::i16, {16, SAMPLEFORMAT_INT}},
        {DType::u32, {32, SAMPLEFORMAT_UINT}},  {DType::i32, {32, SAMPLEFORMAT_INT}},
        {DType::f32, {32, SAMPLEFORMAT_IEEEFP}}, {DType::f64, {64, SAMPLEFORMAT_IEEEFP}}};
    for (const auto& [type, layout] : expected) {
        VolumeInfo info;
        info.dims = {3, 2, 4};
        info.dtype = type;
        const auto path = dir / (std::string(dtype_name(type)) + ".tif");
        write_volume(path, info, std::vector<float>(info.voxels(), 1.f));
        TIFF* tif = TIFFOpen(path.c_str(), "r");
        ASSERT_NE(tif, nullptr);
        EXPECT_EQ(TIFFNumberOfDirectories(tif), 4u) << dtype_name(type);
        std::uint16_t bits = 0, format = 0, compression = 0;
        TIFFGetField(tif, TIFFTAG_BITSPERSAMPLE, &bits);
        TIFFGetField(tif, TIFFTAG_SAMPLEFORMAT, &format);
        TIFFGetField(tif, TIFFTAG_COMPRESSION, &compression);
        EXPECT_EQ(bits, layout.first) << dtype_name(type);
        EXPECT_EQ(format, layout.second) << dtype_name(type);
        EXPECT_EQ(compression, COMPRESSION_NONE) << dtype_name(type);
        TIFFClose(tif);
    }
}

TEST(Tiff, SinkLeavesNoFileBeforeCommitAndNoneWhenAbandoned) {
    TempDir dir;
    const auto path = dir / "v.tif";
    VolumeInfo info;
    info.dims = {4, 3, 2};
    info.dtype = DType::u16;
    {
        auto sink = detail::create_tiff(path, info);
        sink->write_slab(0, 1, std::vector<float>(12, 5.f));
        EXPECT_FALSE(std::filesystem::exists(path));
    }
    EXPECT_FALSE(std::filesystem::exists(path));
    for (const auto& e : std::filesystem::directory_iterator(dir.path()))
        EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
}

TEST(Tiff, TiledPagesReadAcrossTileBordersLikeStrips) {
    TempDir dir;
    const std::uint32_t width = 37, height = 21;
    std::vector<TestPage> pages(3);
    for (std::size_t z = 0; z < pages.size(); ++z) {
        pages[z].width = width;
        pages[z].height = height;
        pages[z].tile = 16;
        pages[z].bytes = u16_page_bytes(width, height, z);
    }
    const auto path = dir / "tiled.tif";
    write_test_tiff(path, pages);
    auto source = detail::open_tiff(path, {});
    EXPECT_EQ(source->dims(), (Dims3{width, height, 3}));
    expect_reads_match(*source, u16_volume(width, height, 3), "tiled");
}

TEST(Tiff, ReducedResolutionPagesAreNotSlices) {
    TempDir dir;
    std::vector<TestPage> pages(3);
    pages[0].bytes = u16_page_bytes(7, 5, 0);
    pages[1] = TestPage{.width = 3, .height = 2, .subfile_type = FILETYPE_REDUCEDIMAGE};
    pages[2].bytes = u16_page_bytes(7, 5, 1);
    const auto path = dir / "thumbnail.tif";
    write_test_tiff(path, pages);
    auto source = detail::open_tiff(path, {});
    EXPECT_EQ(source->dims(), (Dims3{7, 5, 2}));
    expect_reads_match(*source, u16_volume(7, 5, 2), "with thumbnail");
}

TEST(TiffStack, SinglePageFilesAreSlicesInTheirOrderWhateverTheirLayoutAndByteOrder) {
    TempDir dir;
    // Strips, big-endian tiles, LZW strips: the layout may differ from file to file.
    std::vector<std::filesystem::path> files;
    TestPage strips{.rows_per_strip = 2, .bytes = u16_page_bytes(7, 5, 0)};
    TestPage tiles{.tile = 16, .bytes = u16_page_bytes(7, 5, 1)};
    TestPage lzw{.rows_per_strip = 3, .compression = COMPRESSION_LZW, .bytes = u16_page_bytes(7, 5, 2)};
    files.push_back(dir / "slice_000.tif");
    write_test_tiff(files.back(), {strips});
    files.push_back(dir / "slice_001.tif");
    write_test_tiff(files.back(), {tiles}, "wb");
    files.push_back(dir / "slice_002.tif");
    write_test_tiff(files.back(), {lzw});

    auto source = detail::open_tiff_stack(files, {});
    EXPECT_EQ(source->dims(), (Dims3{7, 5, 3}));
    EXPECT_EQ(source->info().dtype, DType::u16);
    EXPECT_EQ(source->info().format, "tiff");
    expect_reads_match(*source, u16_volume(7, 5, 3), "stack");
}

TEST(TiffStack, SecondFileOfAnotherWidthIsRejectedNamingTheFileAndTheWidth) {
    TempDir dir;
    const std::vector<std::filesystem::path> files = {dir / "a.tif", dir / "b.tif", dir / "c.tif"};
    write_test_tiff(files[0], {TestPage{}});
    write_test_tiff(files[1], {TestPage{.width = 8}});
    write_test_tiff(files[2], {TestPage{}});
    ::testing::internal::CaptureStderr();
    try {
        detail::open_tiff_stack(files, {});
        FAIL() << "a stack of different widths was accepted";
    } catch (const FormatError& e) {
        const std::string message = e.what();
        EXPECT_NE(message.find(files[1].string()), std::string::npos) << message;
        EXPECT_NE(message.find("width 8 instead of 7"), std::string::npos) << message;
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST(TiffStack, EmptyListAndMultiPageFilesAreRejected) {
    TempDir dir;
    EXPECT_THROW(detail::open_tiff_stack({}, {}), InvalidArgument);
    const auto path = dir / "two.tif";
    write_test_tiff(path, {TestPage{}, TestPage{}});
    try {
        detail::open_tiff_stack({path}, {});
        FAIL() << "a two-page file was accepted as one slice";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("2 pages"), std::string::npos) << e.what();
    }
}

TEST(Tiff, PagesThatDisagreeAreRejectedNamingThePageAndTheDifference) {
    TempDir dir;
    const auto path = dir / "mixed.tif";
    write_test_tiff(path, {TestPage{}, TestPage{}, TestPage{.height = 4, .bits = 8}});
    try {
        detail::open_tiff(path, {});
        FAIL() << "pages of different heights were accepted";
    } catch (const FormatError& e) {
        const std::string message = e.what();
        EXPECT_NE(message.find(path.string() + " page 2"), std::string::npos) << message;
        EXPECT_NE(message.find("height 4 instead of 5"), std::string::npos) << message;
        EXPECT_NE(message.find("bits per sample 8 instead of 16"), std::string::npos) << message;
    }
}

TEST(Tiff, RgbPagesAreRejected) {
    TempDir dir;
    const auto path = dir / "rgb.tif";
    write_test_tiff(path, {TestPage{.bits = 8, .samples_per_pixel = 3}});
    try {
        detail::open_tiff(path, {});
        FAIL() << "an RGB page was accepted";
    } catch (const FormatError& e) {
        const std::string message = e.what();
        EXPECT_NE(message.find(path.string()), std::string::npos) << message;
        EXPECT_NE(message.find("3 samples per pixel"), std::string::npos) << message;
    }
    EXPECT_THROW(detail::open_tiff_stack({path}, {}), FormatError);
}

TEST(Tiff, UnsupportedBitDepthsAndSampleFormatsAreRejected) {
    TempDir dir;
    const std::pair<TestPage, std::string> cases[] = {
        {TestPage{.bits = 4}, "4-bit unsigned integer"},
        {TestPage{.bits = 16, .sample_format = SAMPLEFORMAT_IEEEFP}, "16-bit floating point"},
        {TestPage{.bits = 64, .sample_format = SAMPLEFORMAT_INT}, "64-bit signed integer"}};
    for (const auto& [page, expected] : cases) {
        const auto path = dir / "odd.tif";
        write_test_tiff(path, {page});
        try {
            detail::open_tiff(path, {});
            FAIL() << expected << " samples were accepted";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
        }
    }
}

TEST(Tiff, GarbageAndTruncatedFilesAreFormatErrorsAndLibtiffPrintsNothing) {
    TempDir dir;
    const auto garbage = dir / "garbage.tif";
    {
        std::ofstream out(garbage, std::ios::binary);
        out << "this is not a TIFF file, just some text that is long enough";
    }
    VolumeInfo info;
    info.dims = {7, 5, 3};
    info.dtype = DType::u16;
    const auto whole = dir / "whole.tif";
    write_volume(whole, info, std::vector<float>(info.voxels(), 7.f));
    const auto size = std::filesystem::file_size(whole);

    ::testing::internal::CaptureStderr();
    try {
        detail::open_tiff(garbage, {});
        ADD_FAILURE() << "garbage was accepted";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find(garbage.string()), std::string::npos) << e.what();
    }
    // Cut inside the header, the first page's directory, the second page, the third page's
    // samples. (The writer puts each page's directory after its samples, so the cuts lose
    // directories; a cut in the last 8 bytes only loses YResolution, which libtiff skips.)
    for (const std::uintmax_t keep : {std::uintmax_t{6}, std::uintmax_t{100}, size / 2, size - 240}) {
        const auto cut = dir / ("cut_" + std::to_string(keep) + ".tif");
        std::filesystem::copy_file(whole, cut);
        std::filesystem::resize_file(cut, keep);
        try {
            detail::open_tiff(cut, {})->read_all();
            ADD_FAILURE() << "a file cut to " << keep << " of " << size << " bytes was read";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find(cut.string()), std::string::npos) << e.what();
        }
    }
    // A directory intact but its strip beyond the end of the file fails when read.
    const auto beyond = dir / "beyond.tif";
    std::filesystem::copy_file(whole, beyond);
    {
        std::fstream file(beyond, std::ios::binary | std::ios::in | std::ios::out);
        std::uint32_t directory = 0;
        file.seekg(4);
        file.read(reinterpret_cast<char*>(&directory), 4);
        std::uint16_t entries = 0;
        file.seekg(directory);
        file.read(reinterpret_cast<char*>(&entries), 2);
        for (std::uint16_t i = 0; i < entries; ++i) {
            std::uint16_t tag = 0;
            file.seekg(directory + 2 + 12 * i);
            file.read(reinterpret_cast<char*>(&tag), 2);
            if (tag != TIFFTAG_STRIPOFFSETS) continue;
            const std::uint32_t offset = 1 << 30;  // one strip: the offset is the entry's value
            file.seekp(directory + 2 + 12 * i + 8);
            file.write(reinterpret_cast<const char*>(&offset), 4);
        }
    }
    try {
        auto source = detail::open_tiff(beyond, {});
        std::vector<float> slice(info.slice_voxels());
        source->read_slab(1, 1, slice);  // the other pages are intact
        source->read_slab(0, 1, slice);
        ADD_FAILURE() << "a strip beyond the end of the file was read";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find(beyond.string() + " page 0"), std::string::npos) << e.what();
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST(Tiff, MissingFileIsAnIoErrorNamingIt) {
    TempDir dir;
    const auto path = dir / "absent.tif";
    try {
        detail::open_tiff(path, {});
        FAIL() << "a missing file was opened";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
    EXPECT_THROW(detail::open_tiff_stack({path}, {}), IoError);
}

}  // namespace
}  // namespace tamr
