#include "tamr/eval/quantization_study.hpp"

#include <algorithm>
#include <fmt/format.h>

#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/core/thread_pool.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/volume/volume_info.hpp"
#include "tamr/tensor/blas.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"

namespace tamr {

std::vector<std::string> thesis_quantization_schemes() {
    std::vector<std::string> s{"U:32 B:32"};
    for (const char* u : {"U:8lin", "U:16lin"})
        for (const char* b : {"B:8lin", "B:8log", "B:8log+", "B:12log", "B:16lin", "B:8logs+"})
            s.push_back(std::string(u) + " " + b);
    return s;
}

namespace {

struct Brick {
    Box box;
    TuckerModel<float> model;
};

Tensor<float> crop(TensorView<const float> volume, const Box& b) {
    const Dims3 size = b.size();
    return Tensor<float>::from(volume.sub_box(std::array<std::size_t, 3>{b.begin[0], b.begin[1], b.begin[2]},
                                              std::array<std::size_t, 3>{size[0], size[1], size[2]}));
}

void paste(TensorView<float> volume, const Box& b, const Tensor<float>& part) {
    const Dims3 size = b.size();
    copy<float, float>(part.view(), volume.sub_box(std::array<std::size_t, 3>{b.begin[0], b.begin[1], b.begin[2]},
                                                   std::array<std::size_t, 3>{size[0], size[1], size[2]}));
}

// Encodes, parses and decodes one model with `scheme`: the reconstruction and payload bytes.
std::pair<Tensor<float>, std::array<std::size_t, 2>> round_trip(const TuckerModel<float>& m, const QuantizationScheme& s) {
    const auto plain = encode_brick(m, s, {false, 3});
    const auto packed = encode_brick(m, s, {true, 3});
    const TuckerModel<float> decoded = BrickPayload::parse(plain).model();
    return {reconstruct(decoded), {plain.size(), packed.size()}};
}

}  // namespace

std::vector<QuantizationRow> run_quantization_study(TensorView<const float> volume, const QuantizationStudyOptions& o) {
    if (volume.order() != 3) throw InvalidArgument("quantization study: the volume must be X x Y x Z");
    const std::vector<std::string> names = o.schemes.empty() ? thesis_quantization_schemes() : o.schemes;
    std::vector<QuantizationScheme> schemes;
    for (const auto& n : names) schemes.push_back(parse_quantization_scheme(n));
    const Tensor<float> original = Tensor<float>::from(volume);
    const double voxels = double(original.numel());
    std::vector<QuantizationRow> rows;
    HooiOptions hooi_options;
    hooi_options.max_iterations = o.hooi_iterations;

    if (o.whole) {
        std::vector<std::size_t> ranks;
        for (std::size_t n = 0; n < 3; ++n) ranks.push_back(std::max<std::size_t>(1, (volume.dim(n) + 1) / 2));
        log_info(fmt::format("whole: rank-({},{},{}) HOOI of {}", ranks[0], ranks[1], ranks[2], volume.shape().to_string()));
        const TuckerModel<float> model = hooi<float>(original.view(), ranks, hooi_options).model;
        for (std::size_t i = 0; i < schemes.size(); ++i) {
            auto [back, bytes] = round_trip(model, schemes[i]);
            const ErrorAccumulator e = compare(original.view(), back.view());
            rows.push_back({schemes[i].name(), "whole", e.snr_db(), e.psnr_db(), double(bytes[0]) / voxels,
                            double(bytes[1]) / voxels});
        }
    }
    if (o.bricked) {
        std::vector<Brick> bricks;
        for (std::size_t z = 0; z < volume.dim(2); z += o.brick)
            for (std::size_t y = 0; y < volume.dim(1); y += o.brick)
                for (std::size_t x = 0; x < volume.dim(0); x += o.brick)
                    bricks.push_back({Box{{x, y, z},
                                          {std::min(x + o.brick, volume.dim(0)), std::min(y + o.brick, volume.dim(1)),
                                           std::min(z + o.brick, volume.dim(2))}},
                                      {}});
        log_info(fmt::format("bricked: {} bricks of {}^3 at rank {}", bricks.size(), o.brick, o.brick_rank));
        {
            // Bricks are the unit of parallel work, each HOOI on single-threaded BLAS.
            Progress progress("decomposing bricks", bricks.size(), "bricks");
            ScopedBlasThreads single(1);
            default_thread_pool().parallel_for(bricks.size(), [&](std::size_t b) {
                const Tensor<float> part = crop(original.view(), bricks[b].box);
                std::vector<std::size_t> r;
                for (std::size_t n = 0; n < 3; ++n) r.push_back(std::min(o.brick_rank, part.dim(n)));
                bricks[b].model = hooi<float>(part.view(), r, hooi_options).model;
                progress.advance(1);
            });
        }
        for (std::size_t i = 0; i < schemes.size(); ++i) {
            Tensor<float> back(original.shape(), uninitialized);
            std::vector<std::array<std::size_t, 2>> sizes(bricks.size());
            {
                ScopedBlasThreads single(1);
                default_thread_pool().parallel_for(bricks.size(), [&](std::size_t b) {
                    auto [part, bytes] = round_trip(bricks[b].model, schemes[i]);
                    paste(back.view(), bricks[b].box, part);
                    sizes[b] = bytes;
                });
            }
            double plain = 0, packed = 0;
            for (const auto& s : sizes) plain += double(s[0]), packed += double(s[1]);
            const ErrorAccumulator e = compare(original.view(), back.view());
            rows.push_back({schemes[i].name(), "bricked", e.snr_db(), e.psnr_db(), plain / voxels, packed / voxels});
        }
    }
    return rows;
}

}  // namespace tamr
