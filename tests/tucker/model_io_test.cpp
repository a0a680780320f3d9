#include "tamr/tucker/model_io.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "support/planted.hpp"

namespace tamr {
namespace {

class ModelIoTest : public ::testing::Test {
protected:
    void SetUp() override {
        dir_ = std::filesystem::temp_directory_path() /
               ("tamr_model_io_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::create_directories(dir_);
    }
    void TearDown() override { std::filesystem::remove_all(dir_); }
    std::filesystem::path dir_;

    static ModelFile tucker_file() {
        ModelFile f;
        f.source_type = DType::i16;
        f.value_min = -1024;
        f.value_max = 3071;
        f.tucker = test::planted_model<float>(Shape{9, 8, 7}, {3, 2, 4}, 1);
        return f;
    }
};

TEST_F(ModelIoTest, TuckerAndCpModelsRoundTripExactly) {
    const ModelFile f = tucker_file();
    write_model(dir_ / "m.tamrmodel", f);
    const ModelFile g = read_model(dir_ / "m.tamrmodel");
    EXPECT_EQ(g.kind, ModelKind::tucker);
    EXPECT_EQ(g.source_type, DType::i16);
    EXPECT_EQ(g.value_min, -1024);
    EXPECT_EQ(g.value_max, 3071);
    EXPECT_EQ(g.tucker.ranks(), f.tucker.ranks());
    EXPECT_EQ(test::max_abs_difference<float>(g.tucker.core.view(), f.tucker.core.view()), 0.0);
    for (std::size_t n = 0; n < 3; ++n)
        EXPECT_EQ(test::max_abs_difference<float>(g.tucker.factors[n].view(), f.tucker.factors[n].view()), 0.0);

    ModelFile c;
    c.kind = ModelKind::cp;
    c.cp.lambda = {3.f, 1.f};
    c.cp.factors = {test::random_tensor<float>(Shape{5, 2}, 1), test::random_tensor<float>(Shape{4, 2}, 2),
                    test::random_tensor<float>(Shape{3, 2}, 3)};
    write_model(dir_ / "c.tamrmodel", c);
    const ModelFile d = read_model(dir_ / "c.tamrmodel");
    EXPECT_EQ(d.kind, ModelKind::cp);
    EXPECT_EQ(d.cp.lambda, c.cp.lambda);
    EXPECT_EQ(test::max_abs_difference<float>(d.cp.factors[2].view(), c.cp.factors[2].view()), 0.0);
    for (const auto& e : std::filesystem::directory_iterator(dir_))
        EXPECT_EQ(e.path().filename().string().find(".partial"), std::string::npos) << e.path();
}

TEST_F(ModelIoTest, CorruptTruncatedAndForeignFilesAreRejectedWithFormatError) {
    const auto path = dir_ / "m.tamrmodel";
    write_model(path, tucker_file());
    std::vector<char> bytes;
    {
        std::ifstream in(path, std::ios::binary);
        bytes.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    }
    auto write_variant = [&](const std::vector<char>& b) {
        std::ofstream out(dir_ / "bad", std::ios::binary | std::ios::trunc);
        out.write(b.data(), static_cast<std::streamsize>(b.size()));
    };
    auto expect_format_error = [&](const std::string& fragment) {
        try {
            read_model(dir_ / "bad");
            ADD_FAILURE() << "expected FormatError containing '" << fragment << "'";
        } catch (const FormatError& e) {
            EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
        }
    };
    std::vector<char> flipped = bytes;
    flipped[bytes.size() / 2] ^= 0x10;
    write_variant(flipped);
    expect_format_error("checksum");
    write_variant(std::vector<char>(bytes.begin(), bytes.end() - 9));
    expect_format_error("bytes");
    write_variant(std::vector<char>(bytes.begin(), bytes.begin() + 20));
    expect_format_error("ends inside");
    std::vector<char> foreign = bytes;
    foreign[0] = 'X';
    write_variant(foreign);
    expect_format_error("magic");
    std::vector<char> big_rank = bytes;
    // The first rank field follows magic(8) version(4) 4 bytes order(4) range(16) dims(24).
    big_rank[8 + 4 + 4 + 4 + 16 + 24] = 100;
    write_variant(big_rank);
    expect_format_error("rank");
    EXPECT_THROW(read_model(dir_ / "missing"), IoError);
}

}  // namespace
}  // namespace tamr
