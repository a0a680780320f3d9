// tamr convert: any readable volume to raw, NRRD or TIFF, optionally cropped, downsampled and
// retyped, streamed in slabs so memory does not grow with the volume.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cstdio>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/volume/block_average.hpp"

namespace tamr::cli {

namespace {

struct ConvertOptions {
    std::string input;
    std::string output;
    InputOptions in;
    std::string type;
    std::string box;
    std::size_t downsample = 1;
};

void run_convert(const ConvertOptions& o) {
    refuse_output_over_input(o.output, {o.input});
    // A raw input without --input-type is read as --type (the type it is kept in).
    InputOptions in = o.in;
    if (in.type.empty()) in.type = o.type;
    auto source = open_input(o.input, in);
    const VolumeInfo& in_info = source->info();
    const Box box = o.box.empty() ? Box{{0, 0, 0}, in_info.dims} : parse_box(o.box);
    for (std::size_t n = 0; n < 3; ++n)
        if (box.end[n] > in_info.dims[n])
            throw InvalidArgument(fmt::format("--box '{}' leaves the volume {}", o.box, dims_to_string(in_info.dims)));
    const std::size_t f = o.downsample;
    const Dims3 size = box.size();
    VolumeInfo out_info;
    out_info.dims = block_average_dims(size, f);
    out_info.dtype = o.type.empty() ? in_info.dtype : parse_dtype(o.type);
    out_info.spacing = {in_info.spacing[0] * double(f), in_info.spacing[1] * double(f), in_info.spacing[2] * double(f)};
    auto sink = create_volume(o.output, out_info);
    log_info(fmt::format("{} {} {} -> {} {} {}", o.input, dims_to_string(in_info.dims), dtype_name(in_info.dtype),
                         o.output, dims_to_string(out_info.dims), dtype_name(out_info.dtype)));

    // Output slabs of `depth` slices, each from f*depth input slices of the box (about 64 MB).
    const std::size_t in_slice = size[0] * size[1];
    const std::size_t depth = std::max<std::size_t>(1, (std::size_t{64} << 20) / (sizeof(float) * in_slice * f));
    std::vector<float> in_slab(in_slice * depth * f);
    std::vector<float> out_slab(out_info.slice_voxels() * depth);
    Progress progress("converting", out_info.bytes());
    for (std::size_t oz = 0; oz < out_info.dims[2]; oz += depth) {
        const std::size_t od = std::min(depth, out_info.dims[2] - oz);
        const std::size_t iz0 = box.begin[2] + oz * f;
        const std::size_t iz1 = std::min(box.end[2], iz0 + od * f);
        Box part = box;
        part.begin[2] = iz0;
        part.end[2] = iz1;
        source->read_box(part, in_slab);
        if (f == 1) {
            sink->write_slab(oz, od, std::span(in_slab).first(in_slice * od));
        } else {
            // Each output voxel is the mean of its f^3 block (fewer voxels at the far edges).
            std::vector<const float*> slices(iz1 - iz0);
            for (std::size_t z = 0; z < slices.size(); ++z) slices[z] = in_slab.data() + in_slice * z;
            block_average(slices, size[0], size[1], f, std::span(out_slab).first(out_info.slice_voxels() * od));
            sink->write_slab(oz, od, std::span(out_slab).first(out_info.slice_voxels() * od));
        }
        progress.advance(out_info.slice_voxels() * od * dtype_size(out_info.dtype));
    }
    sink->commit();
}

}  // namespace

void add_convert_command(CLI::App& app) {
    auto o = std::make_shared<ConvertOptions>();
    CLI::App* cmd = app.add_subcommand("convert", "Convert a volume to .raw, .nrrd, .nhdr or .tif (format from OUT)");
    cmd->add_option("input", o->input, "Volume file (any supported format)")->required();
    cmd->add_option("output", o->output, "Output file: .raw .nrrd .nhdr .tif")->required();
    add_input_options(*cmd, o->in, "--input-type");
    cmd->add_option("--type", o->type, "Output sample type (default: the input's; also a raw input's type when --input-type is not given)");
    cmd->add_option("--box", o->box, "Crop to x0,y0,z0,x1,y1,z1 (voxels, end exclusive)");
    cmd->add_option("--downsample", o->downsample, "Average blocks of N^3 voxels")->check(CLI::Range(1, 64))->capture_default_str();
    cmd->callback([o] { run_convert(*o); });
}

}  // namespace tamr::cli
