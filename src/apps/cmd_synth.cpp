// tamr synth: a generated volume written slab by slab, any size, no input needed.

#include <CLI/CLI.hpp>

#include <cmath>
#include <fmt/format.h>

#include <algorithm>
#include <vector>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/volume/synthetic.hpp"

namespace tamr::cli {

namespace {

struct SynthOptions {
    std::string generator;
    std::string size;
    std::string output;
    std::string type = "f32";
    std::uint64_t seed = 1;
    DentalParameters dental;
    ProceduralParameters procedural;
};

void run_synth(SynthOptions o) {
    const auto d = parse_size_list(o.size, "--size");
    if (d.size() != 3) throw InvalidArgument("--size '" + o.size + "' must be X,Y,Z");
    const Dims3 dims{d[0], d[1], d[2]};
    std::unique_ptr<VolumeSource> source;
    if (o.generator == "dental") {
        o.dental.seed = o.seed;
        source = make_dental_source(dims, o.dental);
    } else if (o.generator == "procedural") {
        o.procedural.seed = o.seed;
        source = make_procedural_source(dims, o.procedural);
    } else {
        source = make_marschner_lobb_source(dims);
    }
    VolumeInfo info = source->info();
    info.dtype = parse_dtype(o.type);
    auto sink = create_volume(o.output, info);
    log_info(fmt::format("{} -> {} ({})", source->name(), o.output, dtype_name(info.dtype)));
    const std::size_t depth = source->slab_depth_for(std::size_t{64} << 20);
    std::vector<float> slab(info.slice_voxels() * depth);
    // Integer outputs span the type's positive range: [0, 1] -> [0, max] (else u8 would hold 0 and 1).
    double full_scale = 1;
    switch (info.dtype) {
        case DType::u8: full_scale = 255; break;
        case DType::i8: full_scale = 127; break;
        case DType::u16: full_scale = 65535; break;
        case DType::i16: full_scale = 32767; break;
        case DType::u32: full_scale = 4294967295.0; break;
        case DType::i32: full_scale = 2147483647.0; break;
        default: break;
    }
    Progress progress("generating", info.bytes());
    for (std::size_t z = 0; z < dims[2]; z += depth) {
        const std::size_t n = std::min(depth, dims[2] - z);
        source->read_slab(z, n, slab);
        if (full_scale != 1)
            for (float& v : std::span(slab).first(info.slice_voxels() * n)) v = static_cast<float>(std::round(v * full_scale));
        sink->write_slab(z, n, std::span(slab).first(info.slice_voxels() * n));
        progress.advance(info.slice_voxels() * n * dtype_size(info.dtype));
    }
    sink->commit();
}

}  // namespace

void add_synth_command(CLI::App& app) {
    auto o = std::make_shared<SynthOptions>();
    CLI::App* cmd = app.add_subcommand("synth", "Generate a volume: dental | marschner-lobb | procedural (docs/synthetic.md)");
    cmd->add_option("generator", o->generator, "dental | marschner-lobb | procedural")
        ->required()
        ->check(CLI::IsMember({"dental", "marschner-lobb", "procedural"}));
    cmd->add_option("--size", o->size, "Dims X,Y,Z")->required();
    cmd->add_option("-o,--output", o->output, "Output file: .raw .nrrd .nhdr .tif")->required();
    cmd->add_option("--type", o->type, "Output sample type: f32/f64 keep the values in [0, 1], integer types scale them to [0, max]")->capture_default_str();
    cmd->add_option("--seed", o->seed, "Seed of the noise and the features")->capture_default_str();
    DentalParameters& dp = o->dental;
    cmd->add_option("--prism-diameter", dp.prism_diameter, "dental: voxels between prism axes")->capture_default_str();
    cmd->add_option("--daily-period", dp.daily_period, "dental: voxels between daily cross-striations")->capture_default_str();
    cmd->add_option("--retzius-period", dp.retzius_period, "dental: voxels between Retzius layers")->capture_default_str();
    cmd->add_option("--retzius-angle", dp.retzius_angle_deg, "dental: degrees between Retzius normal and prism axis")
        ->capture_default_str();
    cmd->add_option("--dental-noise", dp.noise_sigma, "dental: noise standard deviation")->capture_default_str();
    ProceduralParameters& pp = o->procedural;
    cmd->add_option("--levels", pp.levels, "procedural: feature levels (cells of 8, 32, 128, ... voxels)")->capture_default_str();
    cmd->add_option("--empty-fraction", pp.empty_fraction, "procedural: share of empty regions")->capture_default_str();
    cmd->add_option("--procedural-noise", pp.noise_sigma, "procedural: relative noise in features")->capture_default_str();
    cmd->callback([o] { run_synth(*o); });
}

}  // namespace tamr::cli
