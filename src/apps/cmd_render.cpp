// tamr render / tamr slice: images of a .tamr (or of any volume) at a chosen level and rank.
// This first renderer decodes the level on the CPU and ray casts it on the GPU (EGL: NVIDIA or
// Mesa llvmpipe); the paged brick atlas, GPU reconstruction and feature-scale LOD selection
// come next (see the renderer issue).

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
#include "tamr/store/container.hpp"

namespace tamr::cli {

namespace {

struct RenderOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::string size = "512x512";
    std::string camera = "30,20,2.2";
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

// The volume to show, normalized to [0, 1] over the source's range, and its voxel spacing;
// with a feature scale, the bricks chosen for it.
struct Shown {
    Tensor<float> volume;
    std::array<double, 3> spacing{1, 1, 1};
    std::shared_ptr<const ContainerReader> reader;
    std::vector<LodChoice> choices;
};

Shown load(const RenderOptions& o, const RenderSettings* view = nullptr) {
    Shown s;
    double lo = 0, hi = 1;
    if (is_container(o.input)) {
        const auto reader = ContainerReader::open(o.input);
        s.reader = reader;
        if (o.level >= reader->octree().level_count())
            throw InvalidArgument(fmt::format("--level {} outside [0, {}]", o.level, reader->octree().level_count() - 1));
        if (o.feature_scale >= 0) {
            if (o.level || o.rank) throw InvalidArgument("--feature-scale chooses the level and rank of every brick: no --level or --rank");
            LodOptions lod;
            lod.feature_scale = o.feature_scale;
            s.choices = select_lod(*reader, lod, view);
            s.volume = compose_lod(*reader, s.choices);
        } else {
            s.volume = extract_region(*reader, ExtractRequest{o.level, o.rank, {}});
            if (o.mode == "bricks") {
                const Octree& oc = reader->octree();
                for (std::uint64_t i = 0; i < oc.total_bricks(); ++i)
                    if (oc.brick(i).level == o.level) s.choices.push_back({oc.brick(i), std::uint32_t(o.rank ? o.rank : reader->header().rank)});
            }
        }
        lo = reader->header().range.min, hi = reader->header().range.max;
        for (std::size_t n = 0; n < 3; ++n) s.spacing[n] = reader->header().spacing[n] * double(std::size_t(1) << o.level);
    } else {
        if (o.level || o.rank || o.feature_scale >= 0) throw InvalidArgument("--level, --rank and --feature-scale are for .tamr containers");
        if (o.mode == "bricks") throw InvalidArgument("--mode bricks shows the bricks of a .tamr container");
        auto source = open_input(o.input, o.in);
        s.volume = source->read_all();
        s.spacing = source->info().spacing;
        const ValueRange r = source->value_range();
        lo = r.min, hi = r.max;
    }
    const float scale = hi > lo ? float(1.0 / (hi - lo)) : 0.f;
    for (std::size_t i = 0; i < s.volume.numel(); ++i) s.volume.data()[i] = (s.volume.data()[i] - float(lo)) * scale;
    return s;
}

std::pair<std::size_t, std::size_t> parse_size(const std::string& text) {
    std::size_t w = 0, h = 0;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%zux%zu%c", &w, &h, &tail) != 2 || w < 1 || h < 1 || w > 16384 || h > 16384)
        throw InvalidArgument("--size '" + text + "': expected WIDTHxHEIGHT, each in [1, 16384]");
    return {w, h};
}

// The camera of frame f of a path: an orbit turns the azimuth through 360 degrees, a zoom moves
// to a third of the distance.
Camera path_camera(const RenderOptions& o, const Camera& start, std::size_t f) {
    Camera c = start;
    const double t = o.frames > 1 ? double(f) / double(o.frames) : 0.0;
    if (o.path == "orbit") c.azimuth_deg += 360.0 * t;
    else if (o.path == "zoom") c.distance *= 1.0 - (2.0 / 3.0) * (o.frames > 1 ? double(f) / double(o.frames - 1) : 0.0);
    return c;
}

std::string frame_path(const std::string& pattern, std::size_t f) {
    char name[4096];
    std::snprintf(name, sizeof name, pattern.c_str(), static_cast<int>(f));
    return name;
}

void run_render(const RenderOptions& o) {
    RenderSettings s;
    std::tie(s.width, s.height) = parse_size(o.size);
    s.camera = Camera::parse(o.camera);
    s.tf = TransferFunction::preset(o.tf);
    const bool bricks = o.mode == "bricks";  // dvr with the chosen bricks drawn over it (Fig. 6.10)
    s.mode = bricks ? RenderMode::dvr : parse_render_mode(o.mode);
    s.samples_per_voxel = o.samples;
    s.iso = o.iso;
    s.empty_space_skipping = o.skipping;
    if (!o.clip.empty()) s.clip_box = RenderSettings::parse_clip_box(o.clip);
    if (!o.clip_plane.empty()) s.clip_plane = RenderSettings::parse_clip_plane(o.clip_plane);
    if (o.path != "orbit" && o.path != "zoom") throw InvalidArgument("--path " + o.path + " is neither orbit nor zoom");
    const std::size_t frames = std::max<std::size_t>(1, o.frames);
    if (frames > 1) {
        const auto percent = o.output.find('%');
        if (percent == std::string::npos || o.output.find('%', percent + 1) != std::string::npos ||
            o.output.find_first_of("diu", percent) == std::string::npos)
            throw InvalidArgument("--frames needs -o with one %d-style field, e.g. frame_%04d.png");
    }
    const Camera start = s.camera;
    std::unique_ptr<GlContext> context;
    std::unique_ptr<GlRaycaster> gpu;
    std::string device = "CPU reference";
    if (!o.cpu) {
        context = GlContext::create_headless();
        device = context->description();
        gpu = std::make_unique<GlRaycaster>(*context);
    }
    std::string csv = "frame,azimuth_deg,distance,select_ms,decode_ms,upload_ms,render_ms,bricks,coverage\n";
    Shown shown;
    std::vector<LodChoice> previous;
    for (std::size_t f = 0; f < frames; ++f) {
        s.camera = path_camera(o, start, f);
        Stopwatch watch;
        // A frame decodes and uploads only when its selection changed (a view-dependent feature
        // scale) or on the first frame.
        double select_ms = 0, decode_ms = 0, upload_ms = 0;
        bool changed = f == 0;
        if (f > 0 && o.feature_scale >= 0) {
            LodOptions lod;
            lod.feature_scale = o.feature_scale;
            const auto choices = select_lod(*shown.reader, lod, &s);
            select_ms = watch.seconds() * 1e3;
            changed = choices.size() != previous.size() ||
                      !std::equal(choices.begin(), choices.end(), previous.begin(), [](const LodChoice& a, const LodChoice& b) {
                          return a.brick == b.brick && a.rank == b.rank;
                      });
        }
        if (changed) {
            watch.restart();
            shown = load(o, &s);
            decode_ms = watch.seconds() * 1e3;
            previous = shown.choices;
            if (gpu) {
                watch.restart();
                gpu->upload(shown.volume.view(), shown.spacing);
                upload_ms = watch.seconds() * 1e3;
            }
        }
        Image image;
        double render_ms = 0;
        watch.restart();
        if (gpu) {
            image = gpu->render(s);
            render_ms = gpu->last_render_ms();
        } else {
            image = render_cpu(shown.volume.view(), shown.spacing, s);
            render_ms = watch.seconds() * 1e3;
        }
        if (bricks) draw_brick_boxes(image, *shown.reader, shown.choices, s);
        const std::string path = frames > 1 ? frame_path(o.output, f) : o.output;
        write_png(path, image);
        csv += fmt::format("{},{:.3f},{:.4f},{:.2f},{:.2f},{:.2f},{:.2f},{},{:.4f}\n", f, s.camera.azimuth_deg, s.camera.distance,
                           select_ms, decode_ms, upload_ms, render_ms, shown.choices.size(), image.coverage());
        if (frames == 1 || f + 1 == frames) {
            std::printf("tamr render: %s -> %s (%zu frame%s, %zux%zu, %s, %s)\n", o.input.c_str(), path.c_str(), frames,
                        frames > 1 ? "s" : "", s.width, s.height, bricks ? "bricks" : render_mode_name(s.mode).c_str(), device.c_str());
            if (o.feature_scale >= 0) {
                // The selection: bricks per level and rank.
                std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> histogram;
                for (const LodChoice& c : shown.choices) histogram[{c.brick.level, c.rank}]++;
                std::printf("  feature scale %g: %zu bricks;", o.feature_scale, shown.choices.size());
                for (const auto& [key, count] : histogram) std::printf(" level %u rank %u: %zu;", key.first, key.second, count);
                std::printf("\n");
            }
            std::printf("  volume %s: decode %.1f ms, upload %.1f ms, ray casting %.1f ms; %.0f%% of the pixels lit\n",
                        shown.volume.shape().to_string().c_str(), decode_ms, upload_ms, render_ms, 100 * image.coverage());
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
    if (o.axis != "x" && o.axis != "y" && o.axis != "z") throw InvalidArgument("--axis " + o.axis + " is not x, y or z");
    if (!(o.at >= 0 && o.at <= 1)) throw InvalidArgument("--at must be in [0, 1]");
    const TransferFunction tf = TransferFunction::preset(o.tf);
    const Shown shown = load(o);
    const Tensor<float>& v = shown.volume;
    const std::size_t axis = o.axis == "x" ? 0 : o.axis == "y" ? 1 : 2;
    const std::size_t a = axis == 0 ? 1 : 0, b = axis == 2 ? 1 : 2;  // the image's horizontal and vertical axes
    const std::size_t index = std::min(v.dim(axis) - 1, static_cast<std::size_t>(std::lround(o.at * double(v.dim(axis) - 1))));
    Image image{v.dim(a), v.dim(b), std::vector<std::uint8_t>(4 * v.dim(a) * v.dim(b))};
    for (std::size_t r = 0; r < image.height; ++r)
        for (std::size_t c = 0; c < image.width; ++c) {
            std::array<std::size_t, 3> p{};
            p[axis] = index, p[a] = c, p[b] = image.height - 1 - r;  // rows from the top
            const auto e = tf.at(v(p[0], p[1], p[2]));
            std::uint8_t* px = image.rgba.data() + 4 * (c + image.width * r);
            for (std::size_t ch = 0; ch < 3; ++ch) px[ch] = static_cast<std::uint8_t>(std::clamp(e[ch], 0.f, 1.f) * 255.f + 0.5f);
            px[3] = 255;
        }
    write_png(o.output, image);
    std::printf("tamr slice: %s %s = %zu of %zu -> %s (%zux%zu)\n", o.input.c_str(), o.axis.c_str(), index, v.dim(axis), o.output.c_str(),
                image.width, image.height);
}

void add_level_options(CLI::App& cmd, RenderOptions& o) {
    cmd.add_option("input", o.input, ".tamr container (or any volume)")->required();
    add_input_options(cmd, o.in);
    cmd.add_option("-o,--output", o.output, "Output .png")->required();
    cmd.add_option("--level", o.level, "Octree level to show (0 = full resolution)")->capture_default_str();
    cmd.add_option("--rank", o.rank, "Truncate every brick to rank K (default: the stored rank)");
    cmd.add_option("--tf", o.tf, "Transfer function preset: grey, bone, hot")->capture_default_str();
}

}  // namespace

void add_render_command(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    CLI::App* cmd = app.add_subcommand("render", "Ray cast a .tamr (or a volume) to a PNG, on the GPU through EGL (or --cpu)");
    add_level_options(*cmd, *o);
    cmd->add_option("--size", o->size, "Image WIDTHxHEIGHT")->capture_default_str();
    cmd->add_option("--camera", o->camera, "Orbit camera az,el,dist (degrees, degrees, box units: the longest edge is 1)")
        ->capture_default_str();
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
    cmd->add_flag("!--no-skipping", o->skipping, "dvr: sample the empty 8^3 blocks too (for comparison; the image is the same)");
    cmd->add_option("--frames", o->frames, "Frames along --path (-o then needs a %d field, e.g. frame_%04d.png)")->capture_default_str();
    cmd->add_option("--path", o->path, "Camera path: orbit (a full turn) or zoom (to a third of the distance)")->capture_default_str();
    cmd->add_option("--stats", o->stats, "Per-frame statistics CSV: select, decode, upload, render ms, bricks");
    cmd->add_option("--clip", o->clip, "Clip box x0,y0,z0,x1,y1,z1 in [0, 1] volume coordinates");
    cmd->add_option("--clip-plane", o->clip_plane, "Clip plane nx,ny,nz,d: keep the points u (in [0, 1]^3) with n . u <= d");
    cmd->callback([o] { run_render(*o); });

    auto s = std::make_shared<RenderOptions>();
    CLI::App* sl = app.add_subcommand("slice", "A 2-D section of a .tamr (or a volume) through the transfer function, as PNG");
    add_level_options(*sl, *s);
    sl->add_option("--axis", s->axis, "Normal of the section: x, y or z")->capture_default_str();
    sl->add_option("--at", s->at, "Position along the axis, 0..1")->capture_default_str();
    sl->callback([s] { run_slice(*s); });
}

}  // namespace tamr::cli
