// tamr demo: the main job on an embedded default dataset (README's first command): a generated
// multiscale volume decomposed by HOOI, reconstructed three ways and truncated; then compressed
// into a .tamr multiresolution container and extracted back, with its size and PSNR.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>

#include "cli_common.hpp"
#include "tamr/eval/metrics.hpp"
#include "commands.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/tensor/norms.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/config.hpp"
#if TAMR_WITH_GL
#include "tamr/render/cpu_raycaster.hpp"
#include "tamr/render/lod_selection.hpp"
#include "tamr/render/volume_renderer.hpp"
#endif
#include "tamr/hierarchy/global_builder.hpp"
#include "tamr/store/build_header.hpp"
#include "tamr/hierarchy/bricked_builder.hpp"
#include "tamr/store/container.hpp"
#include "tamr/volume/open_volume.hpp"
#include "tamr/volume/raw.hpp"
#include "tamr/volume/synthetic.hpp"

#include <filesystem>

namespace tamr::cli {

namespace {

struct DemoOptions {
    std::size_t size = 128;
    std::size_t rank = 32;
    std::string images = "tamr_demo";
};

#if TAMR_WITH_GL
// Model 2 of the same volume rendered at three feature scales with its bricks drawn (Fig. 6.10):
// the root alone, a mixture, every leaf at full rank. GL through EGL where there is GL (Mesa
// llvmpipe without a GPU), else the CPU reference.
void render_feature_scales(const DemoOptions& o, VolumeSource& source, const Tensor<float>& volume, const std::filesystem::path& dir) {
    GlobalBuildOptions build;
    build.inner = std::max<std::size_t>(16, o.size / 4);
    build.rank = std::min<std::size_t>(32, build.inner);
    build.lod_ranks = default_lod_ranks(build.rank);
    {
        ContainerWriter writer(dir / "volume2.tamr", container_header(source.info(), build));
        build_global(source, writer, build);
        writer.finish();
    }
    const auto reader = ContainerReader::open(dir / "volume2.tamr");
    // Three scales from the stored errors: what the root meets at rank 8, the median rank-8 error
    // of level 1 (about half of it stays coarse), and zero.
    const Octree& octree = reader->octree();
    std::vector<double> level1;
    for (std::uint64_t i = 0; i < octree.total_bricks(); ++i)
        if (octree.brick(i).level == std::min<std::size_t>(1, octree.level_count() - 1)) level1.push_back(reader->entry(i).lod_errors[0]);
    std::nth_element(level1.begin(), level1.begin() + std::ptrdiff_t(level1.size() / 2), level1.end());
    const double scales[3] = {reader->entry(reader->brick_count() - 1).lod_errors[0] * 1.001, level1[level1.size() / 2], 0.0};
    std::filesystem::create_directories(o.images);
    RenderSettings settings;
    settings.width = settings.height = 256;
    settings.camera.distance = 2.8;
    settings.tf = TransferFunction::preset("hot");
    std::unique_ptr<GlContext> gl;
    std::unique_ptr<VolumeRenderer> renderer;
    std::string gl_failure;
    try {
        gl = GlContext::create_headless();
        renderer = std::make_unique<VolumeRenderer>(*gl, reader);
    } catch (const Error& err) {
        gl_failure = err.what();
    }
    std::printf("\n  model 2 (%zu^3 bricks, rank %zu) rendered at three feature scales, bricks drawn:\n", build.inner, build.rank);
    const double lo = reader->header().range.min, hi = reader->header().range.max;
    for (int i = 0; i < 3; ++i) {
        Stopwatch watch;
        LodOptions lod;
        lod.feature_scale = scales[i];
        // The quality of what is shown: the selection's volume against the original.
        const auto choices = select_lod(*reader, lod, &settings);
        Tensor<float> shown = compose_lod(*reader, choices);
        const ErrorAccumulator e = compare(volume.view(), shown.view());
        std::string how;
        Image image;
        if (renderer) {
            image = renderer->render(settings, lod);
            how = fmt::format("GL, {} upload, {:.0f} ms ray casting", renderer->upload_path() == UploadPath::gpu ? "GPU" : "CPU",
                              renderer->stats().render_ms);
        } else {
            for (std::size_t v = 0; v < shown.numel(); ++v) shown.data()[v] = float((shown.data()[v] - lo) / (hi - lo));
            how = "CPU reference: " + gl_failure.substr(0, 40) + "...";
            image = render_cpu(shown.view(), {1, 1, 1}, settings);
        }
        draw_brick_boxes(image, *reader, choices, settings);
        const std::string path = (std::filesystem::path(o.images) / fmt::format("demo_feature_scale{}.png", i + 1)).string();
        write_png(path, image);
        std::printf("  %s: scale %.4g, %zu bricks, PSNR %.2f dB (%s, %.2f s)\n", path.c_str(), scales[i], choices.size(), e.psnr_db(),
                    how.c_str(), watch.seconds());
    }
}
#endif

void run_demo(const DemoOptions& o) {
    const Shape dims{o.size, o.size, o.size};
    Stopwatch watch;
    log_info(fmt::format("generating a {} multiscale volume (blobs, shell, noise)", dims.to_string()));
    const Tensor<float> volume = blobs_volume(dims);
    const double generate_s = watch.seconds();

    const std::vector<std::size_t> ranks(3, std::min(o.rank, o.size));
    HooiOptions options;
    options.on_iteration = [](std::size_t it, double fit) { log_info(fmt::format("HOOI iteration {}: fit {:.6f}", it, fit)); };
    watch.restart();
    HooiResult<float> result = hooi<float>(volume.view(), ranks, options);
    const double hooi_s = watch.seconds();

    std::printf("tamr demo: %s float volume, rank-%zu HOOI (random init, HOEIGS steps)\n",
                dims.to_string().c_str(), ranks[0]);
    std::printf("  generated in %.2f s, decomposed in %.2f s (%zu iterations, fit %.5f)\n", generate_s, hooi_s,
                result.fits.size(), result.fits.back());
    std::printf("  phases: ttm %.3f s, gram %.3f s, eig %.3f s, core %.3f s\n",
                result.times.get("ttm_critical") + result.times.get("ttm_other"), result.times.get("gram"),
                result.times.get("eig"), result.times.get("core"));
    std::printf("\n  %-6s %10s %12s %10s %10s %12s\n", "rank", "NNC", "ratio", "rmse", "psnr_db", "reconstr_s");
    for (std::size_t k : {ranks[0] / 4, ranks[0] / 2, 3 * ranks[0] / 4, ranks[0]}) {
        if (k == 0) continue;
        const std::vector<std::size_t> kk(3, k);
        const TuckerModel<float> model = result.model.truncated(kk);
        watch.restart();
        const Tensor<float> approximation = reconstruct(model);
        const double seconds = watch.seconds();
        const ErrorAccumulator f = compare(volume.view(), approximation.view());
        std::printf("  %-6zu %10zu %11.1f:1 %10.5f %10.2f %12.3f\n", k, model.nnc(),
                    double(volume.numel()) / double(model.nnc()), f.rmse(), f.psnr_db(), seconds);
    }
    // The three reconstructions of Sec. 3.6 on a small truncation, compared element by element.
    const std::vector<std::size_t> small(3, std::min<std::size_t>(4, ranks[0]));
    TuckerModel<float> tiny = result.model.truncated(small);
    const Tensor<float> by_ttm = reconstruct(tiny);
    double worst = 0;
    for (std::size_t i = 0; i < 64; ++i) {
        const std::size_t index[3] = {(i * 37) % o.size, (i * 11) % o.size, (i * 5) % o.size};
        worst = std::max(worst, std::abs(double(reconstruct_element(tiny, index)) - double(by_ttm(index[0], index[1], index[2]))));
    }
    std::printf("\n  element-wise (Eq. 3.21) vs TTM-chain reconstruction at rank 4: max difference %.2e\n", worst);

    // The multiresolution pipeline: compress into a .tamr (model 1), extract it back.
    const TemporaryDirectory scratch("tamr_demo_");
    const std::filesystem::path& dir = scratch.path();
    write_raw(dir / "volume.raw", volume.view(), DType::f32);
    OpenOptions open;
    open.dims = Dims3{o.size, o.size, o.size};
    open.dtype = DType::f32;
    auto source = open_volume((dir / "volume.raw").string(), open);
    ContainerHeader header;
    header.dims = source->dims();
    header.dtype = DType::f32;
    BrickedBuildOptions build;
    header.quantization = build.quantization;
    ContainerWriter writer(dir / "volume.tamr", header);
    watch.restart();
    const BuildReport report = build_bricked(*source, writer, build);
    writer.finish();
    const double build_s = watch.seconds();
    const auto reader = ContainerReader::open(dir / "volume.tamr");
    std::printf("\n  tamr compress (bricked octree, 32^3 bricks, rank 16, %s): %zu levels, %llu bricks in %.2f s\n",
                build.quantization.name().c_str(), reader->octree().level_count(),
                static_cast<unsigned long long>(reader->brick_count()), build_s);
    std::printf("  file %.2f MB = %.3f bytes per voxel (%.1f:1 against float32)\n", double(reader->file_size()) / 1e6,
                double(reader->file_size()) / double(volume.numel()), 4.0 * double(volume.numel()) / double(reader->file_size()));
    std::printf("  %-6s %-6s %-14s %10s\n", "level", "rank", "dims", "psnr_db");
    for (std::size_t k : {4u, 8u, 16u}) {
        ExtractRequest request;
        request.rank = k;
        watch.restart();
        const Tensor<float> back = extract_region(*reader, request);
        const ErrorAccumulator f = compare(volume.view(), back.view());
        std::printf("  %-6d %-6zu %-14s %10.2f   (extracted in %.3f s)\n", 0, k, dims_to_string(reader->octree().level_dims(0)).c_str(),
                    f.psnr_db(), watch.seconds());
    }
#if TAMR_WITH_GL
    if (!o.images.empty()) render_feature_scales(o, *source, volume, dir);
#else
    if (!o.images.empty())
        std::printf("\n  no rendered images: this tamr was built without GL (-DTAMR_WITH_GL=ON builds the renderers)\n");
#endif
    (void)report;
}

}  // namespace

void add_demo_command(CLI::App& app) {
    auto o = std::make_shared<DemoOptions>();
    CLI::App* cmd = app.add_subcommand("demo", "Decompose and reconstruct a generated volume, print the figures");
    cmd->add_option("--size", o->size, "Edge of the generated cube")->check(CLI::Range(8, 1024))->capture_default_str();
    cmd->add_option("--rank", o->rank, "HOOI rank per mode")->check(CLI::Range(1, 1024))->capture_default_str();
    cmd->add_option("--images", o->images, "Directory for the rendered PNGs (empty: render nothing)")->capture_default_str();
    cmd->callback([o] { run_demo(*o); });
}

}  // namespace tamr::cli
