// tamr compress in rate–distortion mode (--psnr, --rmse, --bpv, --step), end to end: the file's
// level 0 as `tamr extract` writes it, in the source's own sample type, meets the target.

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "tamr/config.hpp"
#include "support/cli_runner.hpp"
#include "support/temp_dir.hpp"
#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr {
namespace {

using Outcome = test::CliOutcome;

class CliCoded : public ::testing::Test {
protected:
    Outcome tamr(const std::string& args) { return test::run_tamr(dir_.path(), args, 120); }
    // The searches on the shared volumes: about 60 s each under the sanitizers on this machine
    // kind and twice that on a loaded CI runner, so their guard against a hang is wider.
    Outcome tamr_heavy(const std::string& args) { return test::run_tamr(dir_.path(), args, 900); }
    std::string at(const std::string& name) const { return (dir_ / name).string(); }

    // Blobs scaled to the type's range and rounded: a u8 (0..255) or i16 (-2000..30000) volume
    // of 70 x 45 x 61 voxels, read back as floats holding the integer samples.
    Tensor<float> write_volume(const std::string& name, DType type) {
        Tensor<float> v = blobs_volume(Shape{70, 45, 61}, 5);
        const double lo = type == DType::u8 ? 0 : -2000, hi = type == DType::u8 ? 255 : 30000;
        float mn = v.data()[0], mx = mn;
        for (float x : v.values()) mn = std::min(mn, x), mx = std::max(mx, x);
        for (auto& x : v.values()) x = float(std::nearbyint(lo + (hi - lo) * (x - mn) / (mx - mn)));
        write_raw(dir_ / name, v.view(), type);
        return read_raw(dir_ / name, v.shape(), type);
    }
    static std::string raw_options(DType type) { return std::string(" --dims 70,45,61 --type ") + (type == DType::u8 ? "u8" : "i16"); }

    // Level 0 extracted by the CLI in the source's type, against the source: the PSNR over the
    // source's range.
    double extracted_psnr(const std::string& container, const Tensor<float>& source, DType type, std::size_t rank = 0) {
        const auto back = dir_ / "back.raw";
        const Outcome e = tamr("-q extract " + container + " --level 0" + (rank ? " --rank " + std::to_string(rank) : "") + " -o " + back.string());
        EXPECT_EQ(e.status, 0) << e.err;
        EXPECT_EQ(std::filesystem::file_size(back), source.numel() * dtype_size(type));
        const Tensor<float> v = read_raw(back, source.shape(), type);
        double sum = 0;
        float mn = source.data()[0], mx = mn;
        for (std::size_t i = 0; i < v.numel(); ++i) {
            const double d = double(v.data()[i]) - double(source.data()[i]);
            sum += d * d;
            mn = std::min(mn, source.data()[i]), mx = std::max(mx, source.data()[i]);
        }
        const double rmse = std::sqrt(sum / double(v.numel()));
        return 20 * std::log10(double(mx - mn) / rmse);
    }

    // --psnr P for two P: the extraction's PSNR is in [P, P + 1], and no trial file is left.
    void expect_psnr_targets_met(DType type, const std::string& model = "") {
        const Tensor<float> source = write_volume("v.raw", type);
        for (double p : {38.0, 46.0}) {
            const std::string target = std::to_string(int(p));
            const Outcome c =
                tamr("-q compress " + at("v.raw") + raw_options(type) + " -o " + at("c.tamr") + " --psnr " + target + model);
            ASSERT_EQ(c.status, 0) << c.err;
            const double psnr = extracted_psnr(at("c.tamr"), source, type);
            EXPECT_GE(psnr, p) << dtype_name(type) << " --psnr " << target;
            EXPECT_LE(psnr, p + 1) << dtype_name(type) << " --psnr " << target;
            EXPECT_EQ(test::list_dir(dir_.path()), (std::vector<std::string>{"back.raw", "c.tamr", "stderr", "stdout", "v.raw"}));
        }
    }

    test::TempDir dir_;
};

TEST_F(CliCoded, PsnrTargetsLandInTheirOneDecibelWindowAsExtractedForU8) { expect_psnr_targets_met(DType::u8); }

TEST_F(CliCoded, PsnrTargetsLandInTheirOneDecibelWindowAsExtractedForI16) { expect_psnr_targets_met(DType::i16); }

TEST_F(CliCoded, PsnrTargetsLandInTheirWindowForModelTwo) {
    expect_psnr_targets_met(DType::u8, " --model global --brick 32 --border 2");
}

TEST_F(CliCoded, RmseTargetIsMetAsExtracted) {
    const Tensor<float> source = write_volume("v.raw", DType::i16);
    const double target = 40;  // of a 32000 range
    const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::i16) + " -o " + at("c.tamr") + " --rmse 40");
    ASSERT_EQ(c.status, 0) << c.err;
    const double psnr = extracted_psnr(at("c.tamr"), source, DType::i16);
    const double rmse = 32000 / std::pow(10.0, psnr / 20);
    EXPECT_LE(rmse, target);
    EXPECT_GE(rmse, target * std::pow(10.0, -1.0 / 20));
}

TEST_F(CliCoded, BitsPerVoxelTargetBoundsTheFileSize) {
    const Tensor<float> source = write_volume("v.raw", DType::u8);
    const double voxels = double(source.numel());
    double previous_psnr = 0;
    for (double bpv : {0.5, 2.0}) {
        const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::u8) + " -o " + at("c.tamr") + " --bpv " + std::to_string(bpv));
        ASSERT_EQ(c.status, 0) << c.err;
        const double bits = 8.0 * double(std::filesystem::file_size(dir_ / "c.tamr")) / voxels;
        EXPECT_LE(bits, bpv) << "--bpv " << bpv;
        EXPECT_GE(bits, 0.5 * bpv) << "--bpv " << bpv << ": far smaller than asked";
        const double psnr = extracted_psnr(at("c.tamr"), source, DType::u8);
        EXPECT_GT(psnr, previous_psnr) << "--bpv " << bpv << ": more bits, no better";
        previous_psnr = psnr;
    }
}

// The targets on a real volume, the cranium CT of ../shared/data (skipped where it is absent):
// --psnr 50 extracts (int16) at [50, 51] dB, --bpv 1 lands in [0.99, 1] bits/voxel, in each
// model. Two searches on 7 M voxels per model, the heaviest tests of this suite (each model 12 s
// in release here, about 4 minutes under the sanitizers): one test per model, so that they run
// side by side. The shared NRRD is gzip-compressed: built only where tamr reads it
// (TAMR_WITH_ZLIB).
#if TAMR_WITH_ZLIB
class CliCodedCranium : public CliCoded, public ::testing::WithParamInterface<std::string> {};

TEST_P(CliCodedCranium, TargetsAreMetOnTheSharedCraniumCt) {
    const std::filesystem::path cranium = std::filesystem::path(TAMR_SHARED_DATA) / "cranium_ct_256x256x108_int16.nrrd";
    if (!std::filesystem::exists(cranium)) GTEST_SKIP() << cranium << " is absent";
    const Tensor<float> source = open_volume(cranium.string())->read_all();
    const double voxels = double(source.numel());
    const std::string model = GetParam();
    const Outcome p = tamr_heavy("-q compress " + cranium.string() + " -o " + at("c.tamr") + " --psnr 50" + model);
    ASSERT_EQ(p.status, 0) << p.err;
    const double psnr = extracted_psnr(at("c.tamr"), source, DType::i16);
    EXPECT_GE(psnr, 50) << model;
    EXPECT_LE(psnr, 51) << model;
    // The brick probes keep 44^3 for model 1 on this CT (--psnr 50: merit 53.3 against 52.5 at 64^3)
    // and 24 inner + 2 x 2 border for model 2 (docs/decisions.md, "Model-2 coded bricks of 24³").
    const Outcome info = tamr("-q info " + at("c.tamr") + " --json");
    ASSERT_EQ(info.status, 0) << info.err;
    EXPECT_EQ(nlohmann::json::parse(info.out)["brick_size"].get<int>(), model.empty() ? 44 : 28) << model;
    const Outcome b = tamr_heavy("-q compress " + cranium.string() + " -o " + at("c.tamr") + " --bpv 1" + model);
    ASSERT_EQ(b.status, 0) << b.err;
    const double bits = 8.0 * double(std::filesystem::file_size(dir_ / "c.tamr")) / voxels;
    EXPECT_LE(bits, 1.0) << model;
    EXPECT_GE(bits, 0.99) << model;
}

INSTANTIATE_TEST_SUITE_P(Models, CliCodedCranium, ::testing::Values(std::string(), std::string(" --model global")),
                         [](const ::testing::TestParamInfo<std::string>& i) { return i.param.empty() ? "ModelOne" : "ModelTwo"; });
#endif

// The 8-bit LIDC chest CT (160 x 160 x 48 voxels of its body, so that the sanitizer build runs it
// in well under a minute): --psnr 50 keeps a mixed-bound error-bounded file (docs/decisions.md,
// "Mixed bounds") that lands in [50, 51] as extracted, in well under the bits of the plain
// search's file (--no-residual). The shared NRRD is gzip-compressed: built only where tamr reads
// it (TAMR_WITH_ZLIB).
#if TAMR_WITH_ZLIB
TEST_F(CliCoded, APsnrTargetOnTheSharedLidcCtLandsInItsWindowWithMixedBounds) {
    const std::filesystem::path shared = std::filesystem::path(TAMR_SHARED_DATA) / "lidc2_chest_ct_256x256x133_uint8.nrrd";
    if (!std::filesystem::exists(shared)) GTEST_SKIP() << shared << " is absent";
    const std::string lidc = at("lidc.nrrd");
    ASSERT_EQ(tamr("-q convert " + shared.string() + " " + lidc + " --box 48,48,40,208,208,88").status, 0);
    const Tensor<float> source = open_volume(lidc)->read_all();
    const Outcome p = tamr_heavy("compress " + lidc + " -o " + at("b.tamr") + " --psnr 50 --brick 32");
    ASSERT_EQ(p.status, 0) << p.err;
    EXPECT_NE(p.err.find("kept the error-bounded trial"), std::string::npos) << p.err;
    EXPECT_NE(p.err.find("by brick"), std::string::npos) << p.err;  // two bounds mixed
    const double psnr = extracted_psnr(at("b.tamr"), source, DType::u8);
    EXPECT_GE(psnr, 50);
    EXPECT_LE(psnr, 51);
    const Outcome plain = tamr_heavy("-q compress " + lidc + " -o " + at("p.tamr") + " --psnr 50 --brick 32 --no-residual");
    ASSERT_EQ(plain.status, 0) << plain.err;
    EXPECT_GE(extracted_psnr(at("p.tamr"), source, DType::u8), 50);
    EXPECT_LT(double(std::filesystem::file_size(dir_ / "b.tamr")), 0.6 * double(std::filesystem::file_size(dir_ / "p.tamr")));
}
#endif

TEST_F(CliCoded, EveryRankOfACodedContainerExtractsAndErrorsDoNotGrowWithIt) {
    const Tensor<float> source = write_volume("v.raw", DType::i16);
    const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::i16) + " --brick 32 -o " + at("c.tamr") + " --step 20");
    ASSERT_EQ(c.status, 0) << c.err;
    // Integer output rounds, so the error may wobble by a rounding's worth: PSNR within 0.01 dB.
    double previous = -INFINITY;
    for (std::size_t k : {1u, 2u, 4u, 8u, 16u, 24u, 32u}) {
        const double psnr = extracted_psnr(at("c.tamr"), source, DType::i16, k);
        EXPECT_GE(psnr, previous - 0.01) << "rank " << k;
        previous = psnr;
    }
    EXPECT_NEAR(previous, extracted_psnr(at("c.tamr"), source, DType::i16), 1e-9);
    const Outcome too_high = tamr("-q extract " + at("c.tamr") + " --rank 33 -o " + at("back.raw"));
    EXPECT_NE(too_high.status, 0);
}

TEST_F(CliCoded, BenchLevelDecodesTheWholeLevelAndComparesZfpAtNoLowerPsnr) {
    // bench level reads a float original: the i16 volume's values, as floats.
    const Tensor<float> source = write_volume("v.raw", DType::i16);
    const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::i16) + " -o " + at("c.tamr") + " --step 40");
    ASSERT_EQ(c.status, 0) << c.err;
    const Outcome b = tamr("-q bench level " + at("c.tamr") + " " + at("v.raw") + raw_options(DType::i16) + " --seconds 0.1 --json");
    ASSERT_EQ(b.status, 0) << b.err;
    const auto j = nlohmann::json::parse(b.out);
    EXPECT_EQ(j["voxels"].get<std::size_t>(), source.numel());
    EXPECT_GT(j["tamr"]["voxels_per_second"].get<double>(), 0);
    // The PSNR is of the float extraction (not rounded), ZFP's at least as high.
    EXPECT_NEAR(j["tamr"]["bits_per_voxel"].get<double>(), 8.0 * double(std::filesystem::file_size(dir_ / "c.tamr")) / double(source.numel()), 1e-9);
    EXPECT_EQ(j.contains("zfp_accuracy"), bool(TAMR_WITH_ZFP));
    if (TAMR_WITH_ZFP) {
        EXPECT_GT(j["zfp_accuracy"]["voxels_per_second"].get<double>(), 0);
        EXPECT_GE(j["zfp_accuracy"]["psnr_db"].get<double>(), j["tamr"]["psnr_db"].get<double>());
    }
    EXPECT_NEAR(j["tamr"]["psnr_db"].get<double>(), extracted_psnr(at("c.tamr"), source, DType::i16), 0.05);
}

TEST_F(CliCoded, AModelTwoRankAboveEveryDimRecordsTheRankTheBasesHave) {
    // Issue 16: a 70 x 45 x 61 volume cannot have rank-80 bases; the header said 80, the bases 70.
    const Tensor<float> source = write_volume("v.raw", DType::u8);
    for (const char* mode : {"", " --step 2"}) {
        const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::u8) + " -o " + at("g.tamr") +
                               " --model global --rank 80" + mode);
        ASSERT_EQ(c.status, 0) << mode << "\n" << c.err;
        const Outcome info = tamr("info " + at("g.tamr") + " --json");
        ASSERT_EQ(info.status, 0) << mode << "\n" << info.err;
        // At most the largest dim (70) and the stored brick edge.
        const auto j = nlohmann::json::parse(info.out);
        EXPECT_EQ(j["rank"].get<std::size_t>(), std::min<std::size_t>(70, j["brick_size"].get<std::size_t>())) << info.out;
        EXPECT_GT(extracted_psnr(at("g.tamr"), source, DType::u8), 30.0) << mode;
    }
}

// tamr info --bytes: every byte of the file is in one column, the coded payloads' parts add up
// to their bodies, and a fixed-rank container's payloads are "not entropy coded".
TEST_F(CliCoded, InfoBytesAccountsForEveryByteOfTheFile) {
    write_volume("v.raw", DType::u8);
    for (const char* mode : {" --step 2", " --step 2 --model global --brick 16", " --rank 6 --brick 16"}) {
        const Outcome c = tamr("-q compress " + at("v.raw") + raw_options(DType::u8) + " -o " + at("b.tamr") + mode);
        ASSERT_EQ(c.status, 0) << mode << "\n" << c.err;
        const Outcome info = tamr("info " + at("b.tamr") + " --bytes --json");
        ASSERT_EQ(info.status, 0) << mode << "\n" << info.err;
        const auto j = nlohmann::json::parse(info.out);
        double payloads = 0, coded_parts = 0, plain = 0;
        std::uint64_t coded = 0;
        for (const auto& l : j["levels"]) {
            payloads += l["payload_bytes"].get<double>();
            plain += l["not_entropy_coded"].get<double>();
            for (const char* part : {"payload_headers", "factor_steps", "factor_values", "core_zeros", "core_values", "coder_flush"})
                coded_parts += l[part].get<double>();
            coded += l["coded_bricks"].get<std::uint64_t>();
            EXPECT_LE(l["core_zero_numbers"].get<std::uint64_t>(), l["core_numbers"].get<std::uint64_t>());
            // What the counted decisions leave of a coded body: the range coder's leading zero
            // byte and flush, 4 to 5 bytes a payload (a decision miscounted by a byte would not fit).
            const double flush = l["coder_flush"].get<double>(), bricks = l["coded_bricks"].get<double>();
            EXPECT_GE(flush, 3.9 * bricks) << mode;
            EXPECT_LE(flush, 5 * bricks + 1e-6) << mode;
            EXPECT_NEAR(l["payload_headers"].get<double>(), 44 * bricks, 1e-9) << mode;
        }
        EXPECT_NEAR(payloads + j["header_index_bases_bytes"].get<double>(), j["file_bytes"].get<double>(), 1e-6) << mode;
        EXPECT_NEAR(coded_parts + plain, payloads, 1e-6 * payloads) << mode;
        const bool step = std::string(mode).find("step") != std::string::npos;
        EXPECT_EQ(coded > 0, step) << mode;
        EXPECT_EQ(plain > 0, !step) << mode;
        const Outcome text = tamr("info " + at("b.tamr") + " --bytes");
        ASSERT_EQ(text.status, 0) << text.err;
        EXPECT_NE(text.out.find("where the bytes go"), std::string::npos) << text.out;
    }
    const Outcome volume = tamr("info " + at("v.raw") + raw_options(DType::u8) + " --bytes");
    EXPECT_NE(volume.status, 0);
    EXPECT_NE(volume.err.find("--bytes is for a .tamr"), std::string::npos) << volume.err;
}

TEST_F(CliCoded, TargetsDoNotMixWithRanksQuantizationOrEachOther) {
    write_volume("v.raw", DType::u8);
    const std::string base = "-q compress " + at("v.raw") + raw_options(DType::u8) + " -o " + at("c.tamr");
    for (const char* extra : {" --psnr 40 --rank 8", " --psnr 40 --quant \"U:16lin B:8log+\"", " --bpv 1 --rank 4", " --rmse 2 --zstd",
                              " --psnr 40 --rmse 2", " --psnr 40 --step 1", " --step 0", " --step -1", " --bpv 0", " --rmse -3",
                              " --psnr 40 --model global --quant \"B:8log+\"", " --psnr 40 --model global --zstd",
                              " --rank 8 --no-residual", " --step 4 --no-residual", " --max-error 1 --no-residual"}) {
        const Outcome r = tamr(base + extra);
        EXPECT_NE(r.status, 0) << extra;
        EXPECT_LT(r.status, 128) << extra << "\n" << r.err;
        EXPECT_NE(r.err.find("error"), std::string::npos) << extra << "\n" << r.err;
        EXPECT_FALSE(std::filesystem::exists(dir_ / "c.tamr")) << extra;
    }
}

}  // namespace
}  // namespace tamr
