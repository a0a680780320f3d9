// HDF5 volumes: rank-3 datasets (z, y, x in C order) read by hyperslabs, and the files and
// datasets that must be refused. The files are made here with the HDF5 C API.

#include <gtest/gtest.h>
#include <hdf5.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "../../src/volume/formats.hpp"
#include "support/temp_dir.hpp"
#include "support/volume_checks.hpp"
#include "tamr/core/error.hpp"

namespace tamr {
namespace {

using test::TempDir;

// How a test dataset is stored.
struct Storage {
    std::vector<hsize_t> chunk;  // empty: contiguous
    bool deflate = false;
};

// Writes `samples` (C order) as dataset `name` of `dims` and HDF5 type `file_type`, converting
// from `memory_type`; groups on the way are created.
template <class T>
void write_dataset(hid_t file, const std::string& name, const std::vector<hsize_t>& dims, hid_t file_type,
                   hid_t memory_type, const std::vector<T>& samples, const Storage& storage = {}) {
    const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t creation = H5Pcreate(H5P_DATASET_CREATE);
    if (!storage.chunk.empty()) {
        ASSERT_GE(H5Pset_chunk(creation, static_cast<int>(storage.chunk.size()), storage.chunk.data()), 0);
        if (storage.deflate) {
            ASSERT_GE(H5Pset_deflate(creation, 6), 0);
        }
    }
    const hid_t links = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(links, 1);
    const hid_t dataset = H5Dcreate2(file, name.c_str(), file_type, space, links, creation, H5P_DEFAULT);
    ASSERT_GE(dataset, 0) << name;
    ASSERT_GE(H5Dwrite(dataset, memory_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, samples.data()), 0) << name;
    H5Dclose(dataset);
    H5Pclose(links);
    H5Pclose(creation);
    H5Sclose(space);
}

hid_t create_file(const std::filesystem::path& path) {
    const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    EXPECT_GE(file, 0) << path;
    return file;
}


using test::crop;
using test::expect_bits_equal;

// A 7 x 5 x 3 volume (HDF5 dims 3, 5, 7) whose values say where they are.
constexpr std::size_t x_dim = 7, y_dim = 5, z_dim = 3;
const std::vector<hsize_t> hdf5_dims = {z_dim, y_dim, x_dim};

std::vector<std::uint16_t> u16_samples() {
    std::vector<std::uint16_t> samples;
    for (std::size_t z = 0; z < z_dim; ++z)
        for (std::size_t y = 0; y < y_dim; ++y)
            for (std::size_t x = 0; x < x_dim; ++x) samples.push_back(static_cast<std::uint16_t>(20000 * z + 100 * y + x));
    samples.back() = 65535;
    return samples;
}

std::vector<float> f32_samples() {
    std::vector<float> samples;
    for (std::size_t z = 0; z < z_dim; ++z)
        for (std::size_t y = 0; y < y_dim; ++y)
            for (std::size_t x = 0; x < x_dim; ++x)
                samples.push_back(static_cast<float>(z) - 0.1f * static_cast<float>(y) + 1e-3f * static_cast<float>(x));
    samples[1] = -0.0f;
    samples[2] = 3.0e38f;
    return samples;
}

TEST(Hdf5, ChunkedAndContiguousDatasetsReadExactlyBySlabsAndBoxes) {
    TempDir dir;
    const auto path = dir / "volumes.h5";
    const std::vector<std::uint16_t> u16 = u16_samples();
    const std::vector<float> f32 = f32_samples();
    {
        const hid_t file = create_file(path);
        write_dataset(file, "/contiguous_u16", hdf5_dims, H5T_STD_U16LE, H5T_NATIVE_UINT16, u16);
        write_dataset(file, "/scan/chunked_f32", hdf5_dims, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, f32, {{2, 3, 4}});
        write_dataset(file, "/scan/deflated_u16_be", hdf5_dims, H5T_STD_U16BE, H5T_NATIVE_UINT16, u16, {{1, 2, 7}, true});
        H5Fclose(file);
    }
    const std::vector<float> u16_as_float(u16.begin(), u16.end());
    const struct {
        std::string dataset;
        DType dtype;
        const std::vector<float>& samples;
    } cases[] = {{"/contiguous_u16", DType::u16, u16_as_float},
                 {"/scan/chunked_f32", DType::f32, f32},
                 {"scan/deflated_u16_be", DType::u16, u16_as_float}};
    for (const auto& c : cases) {
        SCOPED_TRACE(c.dataset);
        auto source = detail::open_hdf5(path, c.dataset, {});
        const Dims3 dims = {x_dim, y_dim, z_dim};
        EXPECT_EQ(source->dims(), dims);
        EXPECT_EQ(source->info().dtype, c.dtype);
        EXPECT_EQ(source->info().format, "hdf5");
        EXPECT_EQ(source->info().spacing, (std::array<double, 3>{1, 1, 1}));

        expect_bits_equal(source->read_all().values(), c.samples, "read_all");
        const std::size_t slice = x_dim * y_dim;
        for (std::size_t z0 = z_dim; z0-- > 0;) {  // backwards: any order works
            const std::size_t depth = std::min<std::size_t>(2, z_dim - z0);
            std::vector<float> slab(slice * depth);
            source->read_slab(z0, depth, slab);
            expect_bits_equal(slab, std::span(c.samples).subspan(slice * z0, slice * depth), "slab z " + std::to_string(z0));
        }
        for (const Box& box : {Box{{1, 1, 1}, {6, 4, 3}}, Box{{3, 0, 2}, {4, 5, 3}}, Box{{0, 4, 0}, {7, 5, 3}}}) {
            std::vector<float> got(box.voxels());
            source->read_box(box, got);
            expect_bits_equal(got, crop(c.samples, dims, box), "box at x " + std::to_string(box.begin[0]));
        }
    }
}

TEST(Hdf5, IntegerAndFloatSampleTypesMapToTheirDtypes) {
    TempDir dir;
    const auto path = dir / "types.h5";
    const struct {
        const char* name;
        hid_t type;
        DType dtype;
    } cases[] = {{"u8", H5T_NATIVE_UINT8, DType::u8},    {"i8", H5T_NATIVE_INT8, DType::i8},
                 {"u16", H5T_STD_U16BE, DType::u16},     {"i16", H5T_NATIVE_INT16, DType::i16},
                 {"u32", H5T_NATIVE_UINT32, DType::u32}, {"i32", H5T_STD_I32BE, DType::i32},
                 {"f32", H5T_NATIVE_FLOAT, DType::f32},  {"f64", H5T_IEEE_F64BE, DType::f64}};
    const std::vector<double> samples = {-100, 0, 1, 100, 127, -128};
    {
        const hid_t file = create_file(path);
        for (const auto& c : cases) {
            // Unsigned types get the absolute values (HDF5 would clamp negatives).
            std::vector<double> stored = samples;
            if (c.name[0] == 'u')
                for (double& s : stored) s = std::abs(s);
            write_dataset(file, c.name, {1, 2, 3}, c.type, H5T_NATIVE_DOUBLE, stored);
        }
        H5Fclose(file);
    }
    for (const auto& c : cases) {
        auto source = detail::open_hdf5(path, c.name, {});
        EXPECT_EQ(source->info().dtype, c.dtype) << c.name;
        const Tensor<float> all = source->read_all();
        for (std::size_t i = 0; i < samples.size(); ++i)
            EXPECT_EQ(all.data()[i], static_cast<float>(c.name[0] == 'u' ? std::abs(samples[i]) : samples[i]))
                << c.name << " sample " << i;
    }
}

TEST(Hdf5, SixtyFourBitIntegersAndStringsAreRejectedNamingTheType) {
    TempDir dir;
    const auto path = dir / "odd.h5";
    {
        const hid_t file = create_file(path);
        write_dataset(file, "/i64", {1, 1, 2}, H5T_NATIVE_INT64, H5T_NATIVE_INT64, std::vector<std::int64_t>{1, 2});
        const hid_t string_type = H5Tcopy(H5T_C_S1);
        H5Tset_size(string_type, 4);
        write_dataset(file, "/text", {1, 1, 2}, string_type, string_type, std::vector<char>{'a', 'b', 'c', 0, 'd', 'e', 'f', 0});
        H5Tclose(string_type);
        H5Fclose(file);
    }
    for (const auto& [dataset, expected] : {std::pair{"/i64", "64-bit integer"}, std::pair{"/text", "type string"}}) {
        try {
            detail::open_hdf5(path, dataset, {});
            ADD_FAILURE() << dataset << " was accepted";
        } catch (const FormatError& e) {
            const std::string message = e.what();
            EXPECT_NE(message.find(expected), std::string::npos) << message;
            EXPECT_NE(message.find(dataset), std::string::npos) << message;
        }
    }
}

TEST(Hdf5, MissingDatasetIsNamedAlongWithTheDatasetsThereAre) {
    TempDir dir;
    const auto path = dir / "one.h5";
    {
        const hid_t file = create_file(path);
        write_dataset(file, "/scan/volume", hdf5_dims, H5T_NATIVE_UINT16, H5T_NATIVE_UINT16, u16_samples());
        H5Fclose(file);
    }
    ::testing::internal::CaptureStderr();
    for (const std::string dataset : {"/scan/volumes", "/nothing/here"}) {
        try {
            detail::open_hdf5(path, dataset, {});
            ADD_FAILURE() << dataset << " was opened";
        } catch (const FormatError& e) {
            const std::string message = e.what();
            EXPECT_NE(message.find(path.string()), std::string::npos) << message;
            EXPECT_NE(message.find("no dataset \"" + dataset + "\""), std::string::npos) << message;
            EXPECT_NE(message.find("/scan/volume"), std::string::npos) << message;
        }
    }
    try {
        detail::open_hdf5(path, "/scan", {});
        ADD_FAILURE() << "a group was opened as a dataset";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("\"/scan\" is a group, not a dataset"), std::string::npos) << e.what();
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");  // HDF5's error stack stays quiet
}

TEST(Hdf5, MissingFileIsAnIoErrorAndOtherFilesAFormatErrorNamingThem) {
    TempDir dir;
    const auto absent = dir / "absent.h5";
    try {
        detail::open_hdf5(absent, "/volume", {});
        FAIL() << "a missing file was opened";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find(absent.string()), std::string::npos) << e.what();
    }
    const auto text = dir / "text.h5";
    {
        std::ofstream out(text);
        out << "not HDF5 at all";
    }
    ::testing::internal::CaptureStderr();
    try {
        detail::open_hdf5(text, "/volume", {});
        ADD_FAILURE() << "a text file was opened";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find(text.string() + ": not an HDF5 file"), std::string::npos) << e.what();
    }
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
}

TEST(Hdf5, DatasetsOfRankOtherThanThreeAreRejectedWithTheirRank) {
    TempDir dir;
    const auto path = dir / "image.h5";
    {
        const hid_t file = create_file(path);
        write_dataset(file, "/image", {5, 7}, H5T_NATIVE_FLOAT, H5T_NATIVE_FLOAT, std::vector<float>(35, 1.f));
        write_dataset(file, "/series", {2, 1, 1, 1}, H5T_NATIVE_FLOAT, H5T_NATIVE_FLOAT, std::vector<float>(2, 1.f));
        H5Fclose(file);
    }
    for (const auto& [dataset, expected] : {std::pair{"/image", "rank 2 (dims 5x7)"}, std::pair{"/series", "rank 4"}}) {
        try {
            detail::open_hdf5(path, dataset, {});
            ADD_FAILURE() << dataset << " was accepted";
        } catch (const FormatError& e) {
            const std::string message = e.what();
            EXPECT_NE(message.find(expected), std::string::npos) << message;
            EXPECT_NE(message.find(path.string() + ":" + dataset), std::string::npos) << message;
        }
    }
}

}  // namespace
}  // namespace tamr
