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
#include "tamr/api/container.hpp"
#include "tamr/codec/brick_payload.hpp"
#include "tamr/store/container.hpp"

namespace tamr::cli {

namespace {

struct InfoOptions {
    std::string input;
    InputOptions in;
    bool json = false;
    bool bricks = false;
    bool bytes = false;
};

// Where a container's bytes go (tamr info --bytes): per level, the coded payloads split by what
// their entropy coder spends bits on (CodedBits: the coder's own probabilities), the rest of the
// file (header, index, global bases) once.
// One level's bytes by part (or the file's: `add`).
struct LevelBytes {
    double payloads = 0, headers = 0, steps = 0, factors = 0, zeros = 0, values = 0, flush = 0, plain = 0, residuals = 0;
    std::uint64_t coded = 0, constant = 0, core_numbers = 0, core_zeros = 0;
    void add(const LevelBytes& l) {
        payloads += l.payloads, headers += l.headers, steps += l.steps, factors += l.factors, zeros += l.zeros, values += l.values;
        flush += l.flush, plain += l.plain, residuals += l.residuals, coded += l.coded, constant += l.constant, core_numbers += l.core_numbers, core_zeros += l.core_zeros;
    }
};

void run_bytes_info(const InfoOptions& o, const ContainerReader& reader) {
    const std::size_t levels = reader.octree().level_count();
    std::vector<LevelBytes> rows(levels);
    Progress progress("reading every payload", reader.brick_count(), "bricks");
    for (std::uint64_t i = 0; i < reader.brick_count(); ++i) {
        const BrickEntry& e = reader.entry(i);
        LevelBytes& row = rows[e.brick.level];
        progress.advance(1);
        if (e.is_constant()) {
            ++row.constant;
            continue;
        }
        const auto bytes = reader.payload(i);
        row.payloads += double(bytes.size());
        const auto parts = coded_payload_parts(bytes, reader.name() + " brick " + std::to_string(i));
        if (!parts) {
            row.plain += double(bytes.size());
            continue;
        }
        const CodedBits& b = parts->bits;
        ++row.coded;
        row.headers += double(parts->header_bytes);
        row.residuals += double(parts->residual_bytes);
        row.steps += b.factor_steps / 8, row.factors += b.factor_values / 8, row.zeros += b.core_zeros / 8, row.values += b.core_values / 8;
        row.flush += double(parts->body_bytes) - (b.factor_steps + b.factor_values + b.core_zeros + b.core_values) / 8;
        row.core_numbers += b.core_numbers, row.core_zeros += b.core_zero_count;
    }
    progress.finish();
    LevelBytes total;
    for (const LevelBytes& row : rows) total.add(row);
    const double file = double(reader.file_size()), rest = file - total.payloads;
    if (o.json) {
        nlohmann::json j;
        j["file_bytes"] = reader.file_size();
        j["header_index_bases_bytes"] = rest;
        for (std::size_t l = 0; l < levels; ++l) {
            const LevelBytes& r = rows[l];
            j["levels"].push_back({{"level", l}, {"payload_bytes", r.payloads}, {"payload_headers", r.headers}, {"factor_steps", r.steps},
                                   {"factor_values", r.factors}, {"core_zeros", r.zeros}, {"core_values", r.values}, {"coder_flush", r.flush},
                                   {"not_entropy_coded", r.plain}, {"residuals", r.residuals}, {"coded_bricks", r.coded}, {"constant_bricks", r.constant},
                                   {"core_numbers", r.core_numbers}, {"core_zero_numbers", r.core_zeros}});
        }
        std::printf("%s\n", j.dump(2).c_str());
        return;
    }
    std::printf("%s: %.1f kB, where the bytes go (kB; %% of the file)\n", o.input.c_str(), file / 1e3);
    std::printf("  level  coded  const  payloads  headers  factor steps  factor values   core zeros  core values  flush  plain     residuals\n");
    const auto part = [&](double bytes) { return fmt::format("{:.1f} {:.0f}%", bytes / 1e3, 100 * bytes / file); };
    const auto print = [&](const std::string& name, const LevelBytes& r) {
        std::printf("  %-5s  %5llu  %5llu  %8.1f  %7.1f  %12s  %13s  %11s  %11s  %5.1f  %5.1f  %12s\n", name.c_str(),
                    static_cast<unsigned long long>(r.coded), static_cast<unsigned long long>(r.constant), r.payloads / 1e3, r.headers / 1e3,
                    part(r.steps).c_str(), part(r.factors).c_str(), part(r.zeros).c_str(), part(r.values).c_str(), r.flush / 1e3, r.plain / 1e3,
                    part(r.residuals).c_str());
    };
    for (std::size_t l = 0; l < levels; ++l) print(std::to_string(l), rows[l]);
    print("all", total);
    std::printf("  header, index%s: %.1f kB (%.0f%%)\n", reader.global_bases() ? " and global bases" : "", rest / 1e3, 100 * rest / file);
    if (total.core_numbers)
        std::printf("  core: %llu coded numbers, %.0f%% of them zero, %.3f bits a zero, %.2f bits a non-zero code\n",
                    static_cast<unsigned long long>(total.core_numbers), 100.0 * double(total.core_zeros) / double(total.core_numbers),
                    8 * total.zeros / double(std::max<std::uint64_t>(total.core_zeros, 1)),
                    8 * total.values / double(std::max<std::uint64_t>(total.core_numbers - total.core_zeros, 1)));
}

void run_container_info(const InfoOptions& o) {
    const Container container = Container::open(o.input, 0);
    const ContainerReader* reader = &container.reader();
    if (o.bytes) return run_bytes_info(o, *reader);
    const ContainerHeader& h = reader->header();
    const Octree& octree = reader->octree();
    const std::vector<LevelBricks> kinds = container.level_bricks();
    const double voxels = double(h.dims[0]) * double(h.dims[1]) * double(h.dims[2]);
    if (o.json) {
        std::printf("%s\n", container.info_json(o.bricks).c_str());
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
    std::printf("  level  dims            grid          bricks  constant  floored  payload MB\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l) {
        const auto& g = octree.grid(l);
        std::printf("  %-5zu  %-14s  %-12s  %6llu  %8llu  %7llu  %10.3f\n", l, dims_to_string(octree.level_dims(l)).c_str(),
                    fmt::format("{}x{}x{}", g[0], g[1], g[2]).c_str(), static_cast<unsigned long long>(octree.brick_count(l)),
                    static_cast<unsigned long long>(kinds[l].constant), static_cast<unsigned long long>(kinds[l].floored),
                    double(kinds[l].payload_bytes) / 1e6);
    }
    if (h.lod_ranks.empty()) return;
    std::printf("LOD errors:   mean brick RMSE against the original at full resolution, per rank\n  level");
    for (const std::uint32_t r : h.lod_ranks) std::printf("  %10s", fmt::format("K={}", r).c_str());
    std::printf("\n");
    for (std::size_t l = 0; l < octree.level_count(); ++l) {
        std::printf("  %-5zu", l);
        for (const LodErrorStats& s : container.lod_errors(l)) std::printf("  %10.4g", s.mean);
        std::printf("\n");
    }
}

void run_info(const InfoOptions& o) {
    if (is_container(o.input)) return run_container_info(o);
    if (o.bytes) throw InvalidArgument("--bytes is for a .tamr container; " + o.input + " is a volume");
    if (o.bricks) throw InvalidArgument("--bricks is for a .tamr container; " + o.input + " is a volume");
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
    cmd->add_flag("--bytes", o->bytes,
                  "For a .tamr: where its bytes go per level (payload headers, factor steps and values, core zeros and "
                  "values as the entropy coder spends them; header and index); reads every payload (with --json: as JSON)");
    cmd->callback([o] { run_info(*o); });
}

}  // namespace tamr::cli
