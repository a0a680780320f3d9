// tamr render / tamr slice: images of a .tamr (or of any volume). A container is rendered out of
// core by VolumeRenderer (brick atlas, GPU reconstruction, LOD selection by feature scale, rank
// or level); any other volume is read whole and ray cast from one texture. --cpu renders the
// selection's volume with the CPU reference instead (for comparison, not out of core).

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/render/cpu_raycaster.hpp"
#include "tamr/render/gl_raycaster.hpp"
#include "tamr/render/lod_selection.hpp"
#include "tamr/render/render_files.hpp"
#include "tamr/render/volume_renderer.hpp"
#include "tamr/store/container.hpp"

namespace tamr::cli {

namespace {

struct RenderOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::string size = "512x512";
    std::string camera = "30,20,2.2";
    std::string camera_file, camera_name;
    std::string gpu_budget = "1GiB";
    std::string upload = "auto";
    bool interactive = false;
    std::size_t bricks_per_frame = 64;
    double pixels_per_voxel = 1;
    std::size_t max_bricks = 1 << 20;
    bool preintegrated = true;
    bool shading = false;
    bool level_given = false;
    std::string tf = "grey";
    std::string mode = "dvr";
    std::size_t level = 0;
    std::size_t rank = 0;
    double samples = 2;
    float iso = 0.5f;
    bool cpu = false;
    bool skipping = true;
    double feature_scale = -1;  // < 0: not given
    std::string clip, clip_plane;
    std::size_t frames = 1;
    std::string path = "orbit", stats;
    std::string axis = "z";
    double at = 0.5;
};

// The LOD request of the options for a container: --feature-scale, --level, or by rank
// (--rank K, default the stored rank) refined by screen size.
LodOptions lod_request(const RenderOptions& o) {
    LodOptions lod;
    const int given = int(o.feature_scale >= 0) + int(o.level_given);
    if (given > 1) throw InvalidArgument("--feature-scale and --level each choose the bricks: give one of them");
    if (o.feature_scale >= 0) {
        if (o.rank) throw InvalidArgument("--feature-scale chooses the rank of every brick: no --rank with it");
        lod.by = LodOptions::By::feature_scale;
        lod.feature_scale = o.feature_scale;
    } else if (o.level_given) {
        lod.by = LodOptions::By::level;
        lod.level = o.level;
        lod.rank = o.rank;
    } else {
        lod.by = LodOptions::By::rank;
        lod.rank = o.rank;
    }
    if (!(o.pixels_per_voxel > 0)) throw InvalidArgument("--pixels-per-voxel must be > 0");
    lod.pixels_per_voxel = o.pixels_per_voxel;
    lod.max_bricks = o.max_bricks;
    return lod;
}

// A volume that is not a container, read whole and normalized to [0, 1] over its range.
struct Whole {
    Tensor<float> volume;
    std::array<double, 3> spacing{1, 1, 1};
};

Whole normalized(Tensor<float> volume, const std::array<double, 3>& spacing, double lo, double hi) {
    Whole w{std::move(volume), spacing};
    const float scale = hi > lo ? float(1.0 / (hi - lo)) : 0.f;
    for (std::size_t i = 0; i < w.volume.numel(); ++i) w.volume.data()[i] = (w.volume.data()[i] - float(lo)) * scale;
    return w;
}

Whole read_whole(const RenderOptions& o) {
    auto source = open_input(o.input, o.in);
    const ValueRange r = source->value_range();
    return normalized(source->read_all(), source->info().spacing, r.min, r.max);
}

// The camera of frame f: along a keyframe file, or an orbit (a full turn of the azimuth) or a
// zoom (to a third of the distance) from the start camera.
Camera path_camera(const RenderOptions& o, const Camera& start, const CameraPath* keyframes, std::size_t f, std::size_t frames) {
    if (keyframes) return keyframes->frame(f, frames);
    Camera c = start;
    if (o.path == "orbit") c.azimuth_deg += 360.0 * (frames > 1 ? double(f) / double(frames) : 0.0);
    else if (o.path == "zoom") c.distance *= 1.0 - (2.0 / 3.0) * (frames > 1 ? double(f) / double(frames - 1) : 0.0);
    return c;
}

std::string frame_path(const std::string& pattern, std::size_t f) {
    char name[4096];
    std::snprintf(name, sizeof name, pattern.c_str(), static_cast<int>(f));
    return name;
}

void print_selection(const LodOptions& lod, const std::vector<LodChoice>& choices) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> histogram;
    for (const LodChoice& c : choices) histogram[{c.brick.level, c.rank}]++;
    if (lod.by == LodOptions::By::feature_scale) std::printf("  feature scale %g:", lod.feature_scale);
    else if (lod.by == LodOptions::By::level) std::printf("  level %zu:", lod.level);
    else std::printf("  levels by screen size:");
    std::printf(" %zu bricks;", choices.size());
    for (const auto& [key, count] : histogram) std::printf(" level %u rank %u: %zu;", key.first, key.second, count);
    std::printf("\n");
}

void run_render(const RenderOptions& o) {
    const std::vector<std::string> read = {o.input, o.tf, o.camera_file, o.path};
    refuse_output_over_input(o.output, read);
    if (!o.stats.empty()) refuse_output_over_input(o.stats, read);
    RenderSettings s;
    std::tie(s.width, s.height) = parse_image_size(o.size, "--size");
    if (!o.camera_file.empty()) s.camera = read_camera(o.camera_file, o.camera_name);
    else s.camera = Camera::parse(o.camera);
    s.tf = transfer_function(o.tf);
    const bool bricks = o.mode == "bricks";  // dvr with the chosen bricks drawn over it (Fig. 6.10)
    s.mode = bricks ? RenderMode::dvr : parse_render_mode(o.mode);
    s.samples_per_voxel = o.samples;
    s.iso = o.iso;
    s.empty_space_skipping = o.skipping;
    s.preintegrated = o.preintegrated;
    s.shading = o.shading;
    if (!o.clip.empty()) s.clip_box = RenderSettings::parse_clip_box(o.clip);
    if (!o.clip_plane.empty()) s.clip_plane = RenderSettings::parse_clip_plane(o.clip_plane);
    std::unique_ptr<CameraPath> keyframes;
    if (o.path.size() > 5 && o.path.substr(o.path.size() - 5) == ".json") keyframes = std::make_unique<CameraPath>(read_camera_path(o.path));
    else if (o.path != "orbit" && o.path != "zoom") throw InvalidArgument("--path " + o.path + " is neither orbit, zoom nor a .json camera path");
    const std::size_t frames = std::max<std::size_t>(1, o.frames);
    if (frames > 1) {
        const auto percent = o.output.find('%');
        if (percent == std::string::npos || o.output.find('%', percent + 1) != std::string::npos ||
            o.output.find_first_of("diu", percent) == std::string::npos)
            throw InvalidArgument("--frames needs -o with one %d-style field, e.g. frame_%04d.png");
    }
    if (o.upload != "gpu" && o.upload != "cpu" && o.upload != "auto") throw InvalidArgument("--upload " + o.upload + " is not auto, gpu or cpu");
    const bool container = is_container(o.input);
    if (!container && (o.level_given || o.rank || o.feature_scale >= 0))
        throw InvalidArgument("--level, --rank and --feature-scale are for .tamr containers");
    if (!container && bricks) throw InvalidArgument("--mode bricks shows the bricks of a .tamr container");
    const Camera start = s.camera;

    std::shared_ptr<const ContainerReader> reader;
    LodOptions lod;
    if (container) {
        reader = ContainerReader::open(o.input);
        lod = lod_request(o);
        if (lod.by == LodOptions::By::level && lod.level >= reader->octree().level_count())
            throw InvalidArgument(fmt::format("--level {} outside [0, {}]", lod.level, reader->octree().level_count() - 1));
    }
    std::unique_ptr<GlContext> context;
    std::unique_ptr<VolumeRenderer> renderer;
    std::unique_ptr<GlRaycaster> single;
    std::string device = "CPU reference";
    std::string upload_used = o.upload;
    Whole whole;
    if (!container) whole = read_whole(o);
    if (!o.cpu) {
        context = GlContext::create_headless();
        device = context->description();
        if (container) {
            VolumeRendererOptions ro;
            ro.gpu_budget_bytes = parse_bytes(o.gpu_budget, "--gpu-budget");
            // auto: GPU reconstruction on a GPU; on software GL (llvmpipe) the "GPU" is these CPU
            // cores, where the BLAS decoder is the faster way to the same voxels.
            const bool software = device.find("llvmpipe") != std::string::npos || device.find("softpipe") != std::string::npos;
            ro.upload = o.upload == "cpu" || (o.upload == "auto" && software) ? UploadPath::cpu : UploadPath::gpu;
            upload_used = ro.upload == UploadPath::cpu ? "cpu" : "gpu";
            ro.bricks_per_frame = std::max<std::size_t>(1, o.bricks_per_frame);
            renderer = std::make_unique<VolumeRenderer>(*context, reader, ro);
        } else {
            single = std::make_unique<GlRaycaster>(*context);
            Stopwatch watch;
            single->upload(whole.volume.view(), whole.spacing);
            log_info(fmt::format("uploaded {} in {:.1f} ms", whole.volume.shape().to_string(), watch.seconds() * 1e3));
        }
    }
    std::string csv =
        "frame,azimuth_deg,elevation_deg,distance,select_ms,decode_ms,upload_ms,render_ms,wait_ms,wanted,rendered,missing,decoded,"
        "uploaded_bytes,cache_used,cache_slots,converged,coverage\n";
    double total_ms = 0;
    for (std::size_t f = 0; f < frames; ++f) {
        s.camera = path_camera(o, start, keyframes.get(), f, frames);
        Stopwatch frame_watch;
        Image image;
        FrameStats st;
        std::vector<LodChoice> choices;
        if (renderer) {
            image = renderer->render(s, lod, !o.interactive);
            st = renderer->stats();
            choices = renderer->selection();
        } else if (container) {
            // --cpu: the selection's volume composed on the CPU, then the reference ray caster.
            Stopwatch watch;
            choices = select_lod(*reader, lod, &s);
            st.select_ms = watch.seconds() * 1e3;
            watch.restart();
            const auto& r = reader->header().range;
            const Whole w = normalized(compose_lod(*reader, choices), reader->header().spacing, r.min, r.max);
            st.decode_ms = watch.seconds() * 1e3;
            watch.restart();
            image = render_cpu(w.volume.view(), w.spacing, s);
            st.render_ms = watch.seconds() * 1e3;
            st.wanted = st.rendered = st.decoded = choices.size();
            st.converged = true;
        } else if (single) {
            image = single->render(s);
            st.render_ms = single->last_render_ms();
            st.converged = true;
        } else {
            Stopwatch watch;
            image = render_cpu(whole.volume.view(), whole.spacing, s);
            st.render_ms = watch.seconds() * 1e3;
            st.converged = true;
        }
        if (bricks) draw_brick_boxes(image, *reader, choices, s);
        const std::string path = frames > 1 ? frame_path(o.output, f) : o.output;
        write_png(path, image);
        total_ms += frame_watch.seconds() * 1e3;
        csv += fmt::format("{},{:.3f},{:.3f},{:.4f},{:.2f},{:.2f},{:.2f},{:.2f},{:.2f},{},{},{},{},{},{},{},{},{:.4f}\n", f,
                           s.camera.azimuth_deg, s.camera.elevation_deg, s.camera.distance, st.select_ms, st.decode_ms, st.upload_ms,
                           st.render_ms, st.wait_ms, st.wanted, st.rendered, st.missing, st.decoded, st.uploaded_bytes, st.cache_used,
                           st.cache_slots, st.converged ? 1 : 0, image.coverage());
        if (frames > 1 && (f + 1) % 10 == 0) log_info(fmt::format("frame {} of {}", f + 1, frames));
        if (frames == 1 || f + 1 == frames) {
            std::printf("tamr render: %s -> %s (%zu frame%s, %zux%zu, %s, %s)\n", o.input.c_str(), path.c_str(), frames,
                        frames > 1 ? "s" : "", s.width, s.height, bricks ? "bricks" : render_mode_name(s.mode).c_str(), device.c_str());
            if (container) print_selection(lod, choices);
            std::printf("  last frame: select %.1f ms, decode %.1f ms, upload %.1f ms, ray casting %.1f ms; %zu bricks decoded, "
                        "%zu missing; %.0f%% of the pixels lit\n",
                        st.select_ms, st.decode_ms, st.upload_ms, st.render_ms, st.decoded, st.missing, 100 * image.coverage());
            if (renderer)
                std::printf("  brick cache: %zu of %zu slots (%.0f MiB), %s upload\n", st.cache_used, st.cache_slots,
                            double(st.cache_bytes) / double(1 << 20), upload_used.c_str());
            if (frames > 1) std::printf("  %zu frames in %.2f s (%.1f ms a frame with PNG output)\n", frames, total_ms / 1e3, total_ms / double(frames));
        }
    }
    if (!o.stats.empty()) {
        std::ofstream out(o.stats, std::ios::trunc);
        out << csv;
        if (!out) throw IoError("cannot write " + o.stats);
        log_info("wrote per-frame statistics to " + o.stats);
    }
}

void run_slice(const RenderOptions& o) {
    refuse_output_over_input(o.output, {o.input, o.tf});
    if (o.axis != "x" && o.axis != "y" && o.axis != "z") throw InvalidArgument("--axis " + o.axis + " is not x, y or z");
    if (!(o.at >= 0 && o.at <= 1)) throw InvalidArgument("--at must be in [0, 1]");
    const TransferFunction tf = transfer_function(o.tf);
    Whole shown;
    if (is_container(o.input)) {
        const auto reader = ContainerReader::open(o.input);
        if (o.level >= reader->octree().level_count())
            throw InvalidArgument(fmt::format("--level {} outside [0, {}]", o.level, reader->octree().level_count() - 1));
        const auto& r = reader->header().range;
        shown = normalized(extract_region(*reader, ExtractRequest{o.level, o.rank, {}}), reader->header().spacing, r.min, r.max);
    } else {
        if (o.level || o.rank) throw InvalidArgument("--level and --rank are for .tamr containers");
        shown = read_whole(o);
    }
    const Tensor<float>& v = shown.volume;
    const std::size_t axis = o.axis == "x" ? 0 : o.axis == "y" ? 1 : 2;
    const std::size_t index = std::min(v.dim(axis) - 1, static_cast<std::size_t>(std::lround(o.at * double(v.dim(axis) - 1))));
    const Image image = slice_image(v.data(), {v.dim(0), v.dim(1), v.dim(2)}, axis, index, tf);
    write_png(o.output, image);
    std::printf("tamr slice: %s %s = %zu of %zu -> %s (%zux%zu)\n", o.input.c_str(), o.axis.c_str(), index, v.dim(axis), o.output.c_str(),
                image.width, image.height);
}

void add_level_options(CLI::App& cmd, RenderOptions& o) {
    cmd.add_option("input", o.input, ".tamr container (or any volume)")->required();
    add_input_options(cmd, o.in);
    cmd.add_option("-o,--output", o.output, "Output .png")->required();
    cmd.add_option("--rank", o.rank, "Every brick at rank K (default: the stored rank; the thesis's rank slider)")
        ->check(CLI::Range(1, 4096));
    cmd.add_option("--tf", o.tf, "Transfer function: a preset (grey, bone, hot) or a .json file (points or preset)")->capture_default_str();
}

}  // namespace

void add_render_command(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    CLI::App* cmd = app.add_subcommand("render", "Ray cast a .tamr (or a volume) to a PNG, on the GPU through EGL (or --cpu)");
    add_level_options(*cmd, *o);
    cmd->add_option_function<std::size_t>(
        "--level", [o](const std::size_t& l) { o->level = l, o->level_given = true; },
        "Every brick of this octree level (0 = full resolution); default: levels chosen by screen size")
        ->check(CLI::Range(0, 64));
    cmd->add_option("--size", o->size, "Image WIDTHxHEIGHT")->capture_default_str();
    cmd->add_option("--camera", o->camera, "Orbit camera az,el,dist (degrees, degrees, box units: the longest edge is 1)")
        ->capture_default_str();
    cmd->add_option("--camera-file", o->camera_file, "Camera from a JSON file (tamr view's bookmarks), instead of --camera");
    cmd->add_option("--camera-name", o->camera_name, "With --camera-file: the bookmark of this name (default: the first)");
    cmd->add_option("--gpu-budget", o->gpu_budget, "GPU memory for the brick cache, e.g. 512MiB, 4GiB")->capture_default_str();
    cmd->add_option("--upload", o->upload,
                    "gpu: coefficients to the GPU, reconstructed there; cpu: decoded on the CPU, voxels uploaded; auto: gpu "
                    "unless the GL is software (llvmpipe)")
        ->capture_default_str();
    cmd->add_flag("--interactive", o->interactive,
                  "Frames do not wait for bricks still loading (at most --bricks-per-frame enter a frame; the image refines "
                  "over frames); default: every frame converged");
    cmd->add_option("--bricks-per-frame", o->bricks_per_frame, "--interactive: decode and upload budget per frame")
        ->check(CLI::Range(1, 1 << 20))
        ->capture_default_str();
    cmd->add_option("--pixels-per-voxel", o->pixels_per_voxel,
                    "A brick stays coarse when its voxels would cover fewer pixels than this (Alg. 15); larger = coarser")
        ->capture_default_str();
    cmd->add_option("--max-bricks", o->max_bricks, "Render budget: at most this many bricks (also capped by the GPU budget)")
        ->check(CLI::Range(1, 1 << 30));
    cmd->add_flag("--shading", o->shading, "dvr: shade by the gradient (two-sided Lambert; six more samples a step)");
    cmd->add_flag("!--no-preintegration", o->preintegrated, "dvr: classify each sample alone instead of preintegrated segments");
    cmd->add_option("--mode", o->mode,
                    "dvr (emission-absorption), mip, iso (shaded first hit), normals, bricks (dvr with the bricks drawn, "
                    "coloured by rank)")
        ->capture_default_str();
    cmd->add_option("--feature-scale", o->feature_scale,
                    "Target RMSE (value units): each brick at the coarsest level and smallest rank whose stored LOD error "
                    "meets it (Alg. 15; model 2)");
    cmd->add_option("--iso", o->iso, "iso/normals: threshold in [0, 1] of the value range")->capture_default_str();
    cmd->add_option("--samples-per-voxel", o->samples, "Ray samples per voxel length")->check(CLI::Range(0.1, 64.0))->capture_default_str();
    cmd->add_flag("--cpu", o->cpu, "Render with the CPU reference ray caster instead of OpenGL");
    cmd->add_flag("!--no-skipping", o->skipping, "dvr: sample the transparent blocks too (for comparison; the image is the same)");
    cmd->add_option("--frames", o->frames, "Frames along --path (-o then needs a %d field, e.g. frame_%04d.png)")
        ->check(CLI::Range(1, 100000))
        ->capture_default_str();
    cmd->add_option("--path", o->path,
                    "Camera path: orbit (a full turn), zoom (to a third of the distance) or a .json keyframe file")
        ->capture_default_str();
    cmd->add_option("--stats", o->stats, "Per-frame statistics CSV: ms per stage, bricks wanted/rendered/decoded, cache use");
    cmd->add_option("--clip", o->clip, "Clip box x0,y0,z0,x1,y1,z1 in [0, 1] volume coordinates");
    cmd->add_option("--clip-plane", o->clip_plane, "Clip plane nx,ny,nz,d: keep the points u (in [0, 1]^3) with n . u <= d");
    cmd->callback([o] { run_render(*o); });

    auto s = std::make_shared<RenderOptions>();
    CLI::App* sl = app.add_subcommand("slice", "A 2-D section of a .tamr (or a volume) through the transfer function, as PNG");
    add_level_options(*sl, *s);
    sl->add_option("--level", s->level, "Octree level (0 = full resolution)")->check(CLI::Range(0, 64))->capture_default_str();
    sl->add_option("--axis", s->axis, "Normal of the section: x, y or z")->capture_default_str();
    sl->add_option("--at", s->at, "Position along the axis, 0..1")->capture_default_str();
    sl->callback([s] { run_slice(*s); });
}

}  // namespace tamr::cli
