// tamr info: what a volume file holds.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/progress.hpp"

namespace tamr::cli {

namespace {

struct InfoOptions {
    std::string input;
    InputOptions in;
    bool json = false;
};

void run_info(const InfoOptions& o) {
    auto source = open_input(o.input, o.in);
    const VolumeInfo& info = source->info();
    ValueRange range;
    {
        Progress progress("scanning the value range", info.dims[2], "slices");
        std::size_t reported = 0;
        range = source->value_range([&](std::size_t done, std::size_t) {
            progress.advance(done - reported);
            reported = done;
        });
    }
    if (o.json) {
        nlohmann::json j;
        j["file"] = o.input;
        j["format"] = info.format;
        j["dims"] = {info.dims[0], info.dims[1], info.dims[2]};
        j["dtype"] = std::string(dtype_name(info.dtype));
        j["spacing"] = {info.spacing[0], info.spacing[1], info.spacing[2]};
        j["min"] = range.min;
        j["max"] = range.max;
        j["voxels"] = info.voxels();
        j["bytes"] = info.bytes();
        if (info.slope != 1.0 || info.intercept != 0.0) {
            j["slope"] = info.slope;
            j["intercept"] = info.intercept;
        }
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("file:    %s\n", o.input.c_str());
    std::printf("format:  %s\n", info.format.c_str());
    std::printf("dims:    %zu x %zu x %zu\n", info.dims[0], info.dims[1], info.dims[2]);
    std::printf("type:    %s\n", std::string(dtype_name(info.dtype)).c_str());
    std::printf("spacing: %g x %g x %g\n", info.spacing[0], info.spacing[1], info.spacing[2]);
    std::printf("range:   %.9g .. %.9g\n", range.min, range.max);
    std::printf("size:    %.1f MB (%llu voxels)\n", double(info.bytes()) / 1e6, static_cast<unsigned long long>(info.voxels()));
    if (info.slope != 1.0 || info.intercept != 0.0)
        std::printf("scaling: physical = %g * stored + %g (not applied)\n", info.slope, info.intercept);
}

}  // namespace

void add_info_command(CLI::App& app) {
    auto o = std::make_shared<InfoOptions>();
    CLI::App* cmd = app.add_subcommand("info", "Dims, type, spacing, value range and size of a volume");
    cmd->add_option("input", o->input, "Volume file (any supported format)")->required();
    add_input_options(*cmd, o->in);
    cmd->add_flag("--json", o->json, "One JSON object on stdout: dims, dtype, spacing, min, max, bytes");
    cmd->callback([o] { run_info(*o); });
}

}  // namespace tamr::cli
