// docs/api.md's example: compress a caller's array, open the container, read a box of a coarse
// level at two ranks, and check the round trip. Built against an installed tamr by the tests;
// exits 1 if anything is off.
#include <tamr/tamr.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: tamr_example OUT.tamr\n");
        return 2;
    }
    try {
        // A smooth 64 x 48 x 40 volume of 16-bit samples, x fastest (a C-order (z, y, x) array).
        const tamr::Dims3 dims{64, 48, 40};
        std::vector<std::uint16_t> samples(dims[0] * dims[1] * dims[2]);
        for (std::size_t z = 0; z < dims[2]; ++z)
            for (std::size_t y = 0; y < dims[1]; ++y)
                for (std::size_t x = 0; x < dims[0]; ++x)
                    samples[x + dims[0] * (y + dims[1] * z)] =
                        static_cast<std::uint16_t>(2000 + 1000 * std::sin(0.1 * x) * std::cos(0.13 * y) + 20 * z);

        tamr::CompressOptions options;
        options.psnr = 50;  // the rate–distortion mode: the smallest file at 50 dB
        const tamr::CompressReport report =
            tamr::compress(tamr::ArrayView::contiguous(samples.data(), tamr::DType::u16, dims), argv[1], options);
        std::printf("tamr %s: %llu bytes, %.3f bits/voxel, level 0 at %.2f dB\n", tamr::kVersion,
                    static_cast<unsigned long long>(report.file_bytes), 8.0 * double(report.file_bytes) / double(samples.size()),
                    report.level0_psnr);

        const tamr::Container c = tamr::Container::open(argv[1]);
        std::printf("%zu levels, level 1 is %zu x %zu x %zu, %s samples\n", c.levels(), c.dims(1)[0], c.dims(1)[1], c.dims(1)[2],
                    std::string(tamr::dtype_name(c.dtype())).c_str());

        // Level 0 in the source's type, as `tamr extract` writes it.
        std::vector<std::uint16_t> back(samples.size());
        c.read(tamr::Region{}, tamr::DType::u16, std::as_writable_bytes(std::span(back)));
        double squared = 0;
        for (std::size_t i = 0; i < samples.size(); ++i) squared += std::pow(double(back[i]) - double(samples[i]), 2);
        const tamr::ValueRange range = c.value_range();
        const double psnr = 20 * std::log10((range.max - range.min) / std::sqrt(squared / double(samples.size())));
        std::printf("level 0 read back at %.2f dB\n", psnr);

        // A box of level 1 at full rank and truncated (the multiscale view).
        tamr::Region region;
        region.level = 1;
        region.box = {{4, 4, 2}, {28, 20, 18}};
        std::vector<float> full(24 * 16 * 16), coarse(full.size());
        c.read(region, full);
        region.rank = 2;
        c.read(region, coarse);
        std::printf("level 1 box: voxel (0,0,0) %.1f at full rank, %.1f at rank 2\n", full[0], coarse[0]);
        return psnr >= 49.5 && c.levels() >= 2 ? 0 : 1;
    } catch (const tamr::Error& e) {
        std::fprintf(stderr, "tamr_example: %s\n", e.what());
        return 1;
    }
}
