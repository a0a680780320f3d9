#include "tamr/volume/raw.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "support/temp_dir.hpp"
#include "tamr/core/error.hpp"
#include "tamr/volume/open_volume.hpp"

namespace tamr {
namespace {

std::filesystem::path temp_path(const std::string& name) {
    return std::filesystem::temp_directory_path() /
           ("tamr_raw_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + name);
}

TEST(Raw, EveryTypeRoundTripsAndIntegersRoundAndClamp) {
    Tensor<float> v{3, 2, 2};
    const float values[12] = {0, 1.4f, 1.6f, -3, 250, 300, -200, 7, 8, 9, 10, 0.5f};
    std::memcpy(v.data(), values, sizeof(values));
    for (DType type : {DType::u8, DType::i8, DType::u16, DType::i16, DType::u32, DType::i32, DType::f32, DType::f64}) {
        const auto path = temp_path(std::string(dtype_name(type)));
        write_raw(path, v.view(), type);
        EXPECT_EQ(std::filesystem::file_size(path), 12 * dtype_size(type));
        const Tensor<float> back = read_raw(path, v.shape(), type);
        for (std::size_t i = 0; i < 12; ++i) {
            float expected = values[i];
            if (!dtype_is_float(type))
                expected = static_cast<float>(std::clamp(std::nearbyint(double(values[i])), dtype_lowest(type), dtype_highest(type)));
            EXPECT_EQ(back.data()[i], expected) << dtype_name(type) << " sample " << i;
        }
        std::filesystem::remove(path);
    }
}

TEST(Raw, HeaderBytesAreSkipped) {
    const auto path = temp_path("h");
    {
        std::ofstream out(path, std::ios::binary);
        out.write("HEADER", 6);
        const std::uint16_t samples[4] = {1, 2, 3, 65535};
        out.write(reinterpret_cast<const char*>(samples), sizeof(samples));
    }
    const Tensor<float> v = read_raw(path, Shape{2, 2, 1}, DType::u16, 6);
    EXPECT_EQ(v(1, 1, 0), 65535.f);
    std::filesystem::remove(path);
}

TEST(Raw, SizeMismatchZeroDimsAndMissingFilesAreClearErrors) {
    const auto path = temp_path("s");
    {
        std::ofstream out(path, std::ios::binary);
        out.write("0123456789", 10);
    }
    try {
        read_raw(path, Shape{3, 3, 1}, DType::u8);
        FAIL() << "expected FormatError";
    } catch (const FormatError& e) {
        EXPECT_NE(std::string(e.what()).find("10 bytes"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("need 9"), std::string::npos) << e.what();
    }
    EXPECT_THROW(read_raw(path, Shape{10, 0, 1}, DType::u8), InvalidArgument);
    EXPECT_THROW(read_raw(path, Shape{}, DType::u8), InvalidArgument);
    EXPECT_THROW(read_raw(temp_path("none"), Shape{1, 1, 1}, DType::u8), IoError);
    std::filesystem::remove(path);
}

TEST(RawSink, TwoWritersToOneNameHaveTheirOwnTemporaryFilesAndTheLastCompleteOneWins) {
    test::TempDir dir;
    VolumeInfo info;
    info.dims = {4, 3, 2};
    info.dtype = DType::u8;
    auto first = create_volume(dir / "v.raw", info);
    auto second = create_volume(dir / "v.raw", info);
    first->write_slab(0, 2, std::vector<float>(24, 1.f));
    second->write_slab(0, 2, std::vector<float>(24, 2.f));
    std::vector<std::string> temporaries;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) temporaries.push_back(e.path().filename().string());
    ASSERT_EQ(temporaries.size(), 2u);
    EXPECT_NE(temporaries[0], temporaries[1]);
    for (const auto& n : temporaries) EXPECT_EQ(n.rfind("v.raw.partial-", 0), 0u) << n;
    first->commit();
    second->commit();
    const std::string bytes = test::read_bytes(dir / "v.raw");
    EXPECT_EQ(bytes, std::string(24, '\x02'));
}

}  // namespace
}  // namespace tamr
