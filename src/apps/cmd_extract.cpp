// tamr extract: any region of a .tamr container at any level and rank, as a volume file.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/decode/extract.hpp"

namespace tamr::cli {

namespace {

struct ExtractOptions {
    std::string input;
    std::string output;
    std::size_t level = 0;
    std::size_t rank = 0;
    std::string box;
    std::string type;
};

void run_extract(const ExtractOptions& o) {
    refuse_output_over_input(o.output, {o.input});
    const auto reader = ContainerReader::open(o.input);
    const ContainerHeader& h = reader->header();
    ExtractRequest request;
    request.level = o.level;
    request.rank = o.rank;
    if (o.level >= reader->octree().level_count())
        throw InvalidArgument(fmt::format("--level {} outside [0, {}]", o.level, reader->octree().level_count() - 1));
    const Dims3& dims = reader->octree().level_dims(o.level);
    request.box = o.box.empty() ? Box{{0, 0, 0}, dims} : parse_box(o.box);
    for (std::size_t n = 0; n < 3; ++n)
        if (request.box.end[n] > dims[n])
            throw InvalidArgument(fmt::format("--box '{}' leaves level {} of dims {}", o.box, o.level, dims_to_string(dims)));
    VolumeInfo info;
    info.dims = request.box.size();
    info.dtype = o.type.empty() ? h.dtype : parse_dtype(o.type);
    const double scale = double(std::size_t{1} << o.level);
    info.spacing = {h.spacing[0] * scale, h.spacing[1] * scale, h.spacing[2] * scale};
    auto sink = create_volume(o.output, info);
    log_info(fmt::format("{}: level {} box {} rank {} -> {} ({})", o.input, o.level, dims_to_string(info.dims),
                         o.rank ? o.rank : h.rank, o.output, dtype_name(info.dtype)));
    Progress progress("extracting", info.bytes());
    extract(*reader, request, [&](std::size_t z, std::size_t depth, std::span<const float> data) {
        sink->write_slab(z, depth, data);
        progress.advance(info.slice_voxels() * depth * dtype_size(info.dtype));
    });
    sink->commit();
}

}  // namespace

void add_extract_command(CLI::App& app) {
    auto o = std::make_shared<ExtractOptions>();
    CLI::App* cmd = app.add_subcommand("extract", "Extract a region of a .tamr at any level and rank");
    cmd->add_option("input", o->input, ".tamr container")->required();
    cmd->add_option("-o,--output", o->output, "Output: .raw .nrrd .nhdr .tif")->required();
    cmd->add_option("--level", o->level, "Octree level (0 = full resolution; level L has dims ceil(dims/2^L))")
        ->check(CLI::Range(0, 64))
        ->capture_default_str();
    cmd->add_option("--rank", o->rank, "Truncate every brick to rank K (default: the stored rank)")->check(CLI::Range(1, 4096));
    cmd->add_option("--box", o->box, "x0,y0,z0,x1,y1,z1 in level voxels, end exclusive (default: all)");
    cmd->add_option("--type", o->type, "Output sample type (default: the volume's)");
    cmd->callback([o] { run_extract(*o); });
}

}  // namespace tamr::cli
