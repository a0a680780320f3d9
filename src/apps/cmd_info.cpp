// tamr info: what a volume file holds.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/progress.hpp"
#include "tamr/store/container.hpp"

namespace tamr::cli {

namespace {

struct InfoOptions {
    std::string input;
    InputOptions in;
    bool json = false;
    bool bricks = false;
};

// Mean, standard deviation and maximum of the brick LOD errors of one level and rank.
struct LodStats {
    double mean = 0, std = 0, max = 0;
};

std::vector<std::vector<LodStats>> lod_statistics(const ContainerReader& reader) {
    const std::size_t levels = reader.octree().level_count(), ranks = reader.header().lod_ranks.size();
    std::vector<std::vector<LodStats>> out(levels, std::vector<LodStats>(ranks));
    std::vector<std::vector<double>> sum(levels, std::vector<double>(ranks)), squares = sum;
    std::vector<std::uint64_t> count(levels, 0);
    for (std::uint64_t i = 0; i < reader.brick_count(); ++i) {
        const BrickEntry& e = reader.entry(i);
        count[e.brick.level]++;
        for (std::size_t r = 0; r < ranks; ++r) {
            const double v = e.lod_errors[r];
            sum[e.brick.level][r] += v;
            squares[e.brick.level][r] += v * v;
            out[e.brick.level][r].max = std::max(out[e.brick.level][r].max, v);
        }
    }
    for (std::size_t l = 0; l < levels; ++l)
        for (std::size_t r = 0; r < ranks; ++r) {
            const double n = double(std::max<std::uint64_t>(1, count[l]));
            out[l][r].mean = sum[l][r] / n;
            out[l][r].std = std::sqrt(std::max(0.0, squares[l][r] / n - out[l][r].mean * out[l][r].mean));
        }
    return out;
}

void run_container_info(const InfoOptions& o) {
    const auto reader = ContainerReader::open(o.input);
    const ContainerHeader& h = reader->header();
    const Octree& octree = reader->octree();
    std::vector<std::uint64_t> constant(octree.level_count(), 0), payload(octree.level_count(), 0);
    for (std::uint64_t i = 0; i < reader->brick_count(); ++i) {
        const BrickEntry& e = reader->entry(i);
        if (e.is_constant()) constant[e.brick.level]++;
        payload[e.brick.level] += e.size;
    }
    const double voxels = double(h.dims[0]) * double(h.dims[1]) * double(h.dims[2]);
    if (o.json) {
        nlohmann::json j;
        j["file"] = o.input;
        j["format"] = "tamr";
        j["model"] = h.model == ModelType::bricked ? "bricked" : "global";
        j["dims"] = {h.dims[0], h.dims[1], h.dims[2]};
        j["dtype"] = std::string(dtype_name(h.dtype));
        j["spacing"] = {h.spacing[0], h.spacing[1], h.spacing[2]};
        j["min"] = h.range.min;
        j["max"] = h.range.max;
        j["brick_size"] = octree.brick_size();
        j["brick_inner"] = h.inner;
        j["border"] = h.border;
        j["rank"] = h.rank;
        j["quantization"] = h.quantization.name();
        j["bytes"] = reader->file_size();
        j["bytes_per_voxel"] = double(reader->file_size()) / voxels;
        j["bases_bytes"] = reader->bases().size();
        nlohmann::json levels = nlohmann::json::array();
        for (std::size_t l = 0; l < octree.level_count(); ++l) {
            const Dims3& d = octree.level_dims(l);
            const auto& g = octree.grid(l);
            levels.push_back({{"level", l}, {"dims", {d[0], d[1], d[2]}}, {"grid", {g[0], g[1], g[2]}},
                              {"bricks", octree.brick_count(l)}, {"constant_bricks", constant[l]}, {"payload_bytes", payload[l]}});
        }
        j["lod_ranks"] = h.lod_ranks;
        if (!h.lod_ranks.empty()) {
            // RMSE against the original at full resolution per brick (Sec. 6.3): mean, std, max
            // over the bricks of each level, per LOD rank.
            const auto stats = lod_statistics(*reader);
            for (std::size_t l = 0; l < octree.level_count(); ++l) {
                nlohmann::json errors = nlohmann::json::array();
                for (std::size_t r = 0; r < h.lod_ranks.size(); ++r)
                    errors.push_back({{"rank", h.lod_ranks[r]}, {"mean", stats[l][r].mean}, {"std", stats[l][r].std},
                                      {"max", stats[l][r].max}});
                levels[l]["lod_errors"] = errors;
            }
        }
        j["levels"] = levels;
        if (o.bricks) {
            nlohmann::json bricks = nlohmann::json::array();
            for (std::uint64_t i = 0; i < reader->brick_count(); ++i) {
                const BrickEntry& e = reader->entry(i);
                nlohmann::json b{{"node", i},
                                 {"level", e.brick.level},
                                 {"position", {e.brick.position[0], e.brick.position[1], e.brick.position[2]}},
                                 {"constant", e.is_constant()},
                                 {"rank", e.rank},
                                 {"bytes", e.size}};
                if (e.is_constant()) b["value"] = e.constant;
                b["lod_errors"] = std::vector<float>(e.lod_errors.begin(), e.lod_errors.begin() + std::ptrdiff_t(h.lod_ranks.size()));
                bricks.push_back(std::move(b));
            }
            j["bricks"] = bricks;
        }
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("file:         %s (tamr container, %s model)\n", o.input.c_str(), h.model == ModelType::bricked ? "bricked" : "global");
    std::printf("dims:         %zu x %zu x %zu %s, spacing %g x %g x %g, range %.9g .. %.9g\n", h.dims[0], h.dims[1], h.dims[2],
                std::string(dtype_name(h.dtype)).c_str(), h.spacing[0], h.spacing[1], h.spacing[2], h.range.min, h.range.max);
    std::printf("bricks:       %zu^3 (%u inner + %u border), rank %u, %s\n", octree.brick_size(), h.inner, h.border, h.rank,
                h.quantization.name().c_str());
    std::printf("size:         %.2f MB, %.4f bytes per voxel", double(reader->file_size()) / 1e6, double(reader->file_size()) / voxels);
    if (reader->global_bases()) std::printf(" (global bases %.3f MB)", double(reader->bases().size()) / 1e6);
    std::printf("\n");
    std::printf("  level  dims            grid          bricks  constant  payload MB\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l) {
        const auto& g = octree.grid(l);
        std::printf("  %-5zu  %-14s  %-12s  %6llu  %8llu  %10.3f\n", l, dims_to_string(octree.level_dims(l)).c_str(),
                    fmt::format("{}x{}x{}", g[0], g[1], g[2]).c_str(), static_cast<unsigned long long>(octree.brick_count(l)),
                    static_cast<unsigned long long>(constant[l]), double(payload[l]) / 1e6);
    }
    if (h.lod_ranks.empty()) return;
    std::printf("LOD errors:   mean brick RMSE against the original at full resolution, per rank\n  level");
    for (const std::uint32_t r : h.lod_ranks) std::printf("  %10s", fmt::format("K={}", r).c_str());
    std::printf("\n");
    const auto stats = lod_statistics(*reader);
    for (std::size_t l = 0; l < octree.level_count(); ++l) {
        std::printf("  %-5zu", l);
        for (const LodStats& s : stats[l]) std::printf("  %10.4g", s.mean);
        std::printf("\n");
    }
}

void run_info(const InfoOptions& o) {
    if (is_container(o.input)) return run_container_info(o);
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
    CLI::App* cmd = app.add_subcommand("info", "Dims, type, spacing, range and size of a volume, or the header and levels of a .tamr");
    cmd->add_option("input", o->input, "Volume file (any supported format)")->required();
    add_input_options(*cmd, o->in);
    cmd->add_flag("--json", o->json,
                  "One JSON object on stdout: dims, dtype, spacing, min, max, bytes; for a .tamr also its levels and "
                  "their LOD errors");
    cmd->add_flag("--bricks", o->bricks, "With --json on a .tamr: every brick's index entry, its LOD errors included");
    cmd->callback([o] { run_info(*o); });
}

}  // namespace tamr::cli
