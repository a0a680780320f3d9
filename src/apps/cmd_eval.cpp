// tamr eval ...: the evaluation studies. `quantization` redoes the thesis's Fig. 5.3.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/decode/extract.hpp"
#include "tamr/eval/bar_chart.hpp"
#include "tamr/eval/metrics.hpp"
#include "tamr/eval/quantization_study.hpp"
#include "tamr/eval/studies.hpp"
#include "tamr/hierarchy/global_bases.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/block_average.hpp"

namespace tamr::cli {

namespace {

struct QuantizationOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::vector<std::string> schemes;
    bool no_whole = false;
    bool no_bricked = false;
    std::size_t brick = 32;
    std::size_t rank = 16;
};

std::string csv_number(double v) { return std::isfinite(v) ? fmt::format("{:.4f}", v) : std::string(v > 0 ? "inf" : "nan"); }

void run_quantization(const QuantizationOptions& o) {
    auto source = open_input(o.input, o.in);
    log_info(fmt::format("reading {} ({} {})", o.input, dims_to_string(source->dims()), dtype_name(source->info().dtype)));
    const Tensor<float> volume = source->read_all();
    QuantizationStudyOptions options;
    options.schemes = o.schemes;
    options.whole = !o.no_whole;
    options.bricked = !o.no_bricked;
    options.brick = o.brick;
    options.brick_rank = o.rank;
    const std::vector<QuantizationRow> rows = run_quantization_study(volume.view(), options);

    const std::filesystem::path dir = o.output;
    std::filesystem::create_directories(dir);
    const auto csv = dir / "quantization.csv";
    {
        std::ofstream out(std::filesystem::path(csv).concat(".partial"), std::ios::trunc);
        out << "scheme,layout,snr_db,psnr_db,bytes_per_voxel,zstd_bytes_per_voxel\n";
        for (const auto& r : rows)
            out << r.scheme << "," << r.layout << "," << csv_number(r.snr_db) << "," << csv_number(r.psnr_db) << ","
                << fmt::format("{:.6f}", r.bytes_per_voxel) << "," << fmt::format("{:.6f}", r.lossless_bytes_per_voxel) << "\n";
        if (!out) throw IoError("cannot write " + csv.string());
    }
    std::filesystem::rename(std::filesystem::path(csv).concat(".partial"), csv);

    BarChart chart;
    chart.title = "Quantization error, " + std::filesystem::path(o.input).filename().string() + " (cf. thesis Fig. 5.3)";
    chart.y_label = "SNR [dB]";
    for (const auto& r : rows)
        if (std::find(chart.categories.begin(), chart.categories.end(), r.scheme) == chart.categories.end())
            chart.categories.push_back(r.scheme);
    for (const char* layout : {"whole", "bricked"}) {
        std::vector<double> values(chart.categories.size(), NAN);
        bool any = false;
        for (const auto& r : rows)
            if (r.layout == layout) {
                const auto at = std::find(chart.categories.begin(), chart.categories.end(), r.scheme) - chart.categories.begin();
                values[static_cast<std::size_t>(at)] = r.snr_db;
                any = true;
            }
        if (!any) continue;
        chart.series.push_back(layout);
        chart.values.push_back(values);
    }
    write_svg(chart, dir / "quantization.svg");
    std::printf("%-20s %-8s %9s %9s %9s %9s\n", "scheme", "layout", "snr_db", "psnr_db", "B/voxel", "zstd");
    for (const auto& r : rows)
        std::printf("%-20s %-8s %9.2f %9.2f %9.4f %9.4f\n", r.scheme.c_str(), r.layout.c_str(), r.snr_db, r.psnr_db,
                    r.bytes_per_voxel, r.lossless_bytes_per_voxel);
    log_info("wrote " + csv.string() + " and " + (dir / "quantization.svg").string());
}

struct LevelsOptions {
    std::string container;
    std::string input;
    InputOptions in;
    std::string ranks = "4,8,12,16";
    std::size_t levels = 2;
    std::string csv;
};

void run_levels(const LevelsOptions& o) {
    const auto reader = ContainerReader::open(o.container);
    auto source = open_input(o.input, o.in);
    if (source->dims() != reader->header().dims) throw InvalidArgument(o.input + " does not have the dims of " + o.container);
    Tensor<float> original = source->read_all();
    const auto ranks = parse_size_list(o.ranks, "--ranks");
    std::string csv = "level,rank,psnr_db,snr_db,rmse,bytes_per_voxel\n";
    const double bytes_per_voxel = double(reader->file_size()) / double(reader->header().dims[0] * reader->header().dims[1] * reader->header().dims[2]);
    std::printf("%s: %.4f bytes per voxel\n%-6s %-5s %9s %9s %12s\n", o.container.c_str(), bytes_per_voxel, "level", "rank", "psnr_db",
                "snr_db", "rmse");
    for (std::size_t level = 0; level < std::min(o.levels, reader->octree().level_count()); ++level) {
        if (level > 0) original = block_average(original.view());
        for (std::size_t k : ranks) {
            if (k > reader->header().rank) continue;
            ExtractRequest request;
            request.level = level;
            request.rank = k;
            const Tensor<float> back = extract_region(*reader, request);
            const ErrorAccumulator e = compare(original.view(), back.view());
            std::printf("%-6zu %-5zu %9.2f %9.2f %12.6g\n", level, k, e.psnr_db(), e.snr_db(), e.rmse());
            csv += fmt::format("{},{},{:.4f},{:.4f},{:.6g},{:.6f}\n", level, k, e.psnr_db(), e.snr_db(), e.rmse(), bytes_per_voxel);
        }
    }
    if (!o.csv.empty()) {
        std::ofstream out(o.csv, std::ios::trunc);
        out << csv;
        if (!out) throw IoError("cannot write " + o.csv);
    }
}

struct LodOptions {
    std::vector<std::string> containers;
    std::string output;
};

// Fig. 6.9: mean +- std of the brick LOD errors per level and rank, normalized by the range.
void run_lod(const LodOptions& o) {
    const std::filesystem::path dir(o.output);
    std::filesystem::create_directories(dir);
    std::string csv = "dataset,level,rank,bricks,mean,std,max\n";
    for (const std::string& path : o.containers) {
        const auto reader = ContainerReader::open(path);
        const ContainerHeader& h = reader->header();
        if (h.lod_ranks.empty()) throw InvalidArgument(path + " records no LOD errors (a model-1 container?)");
        const double range = h.range.max > h.range.min ? h.range.max - h.range.min : 1.0;
        const std::size_t levels = reader->octree().level_count(), ranks = h.lod_ranks.size();
        std::vector<std::vector<double>> sum(levels, std::vector<double>(ranks)), squares = sum, max = sum;
        std::vector<std::size_t> count(levels, 0);
        for (std::uint64_t i = 0; i < reader->brick_count(); ++i) {
            const BrickEntry& e = reader->entry(i);
            count[e.brick.level]++;
            for (std::size_t r = 0; r < ranks; ++r) {
                const double v = e.lod_errors[r] / range;
                sum[e.brick.level][r] += v;
                squares[e.brick.level][r] += v * v;
                max[e.brick.level][r] = std::max(max[e.brick.level][r], v);
            }
        }
        const std::string name = std::filesystem::path(path).stem().string();
        BarChart chart;
        chart.title = name + ": mean normalized brick RMSE per level and rank (Fig. 6.9)";
        chart.y_label = "brick RMSE / range";
        for (const std::uint32_t r : h.lod_ranks) chart.categories.push_back(fmt::format("rank {}", r));
        // Coarsest level first, as the thesis's chart (root ... leaves).
        for (std::size_t l = levels; l-- > 0;) {
            chart.series.push_back(l == levels - 1 ? fmt::format("level {} (root)", l) : fmt::format("level {}", l));
            std::vector<double> means, stds;
            for (std::size_t r = 0; r < ranks; ++r) {
                const double n = double(std::max<std::size_t>(1, count[l]));
                const double mean = sum[l][r] / n, sd = std::sqrt(std::max(0.0, squares[l][r] / n - mean * mean));
                means.push_back(mean);
                stds.push_back(sd);
                csv += fmt::format("{},{},{},{},{:.6g},{:.6g},{:.6g}\n", name, l, h.lod_ranks[r], count[l], mean, sd, max[l][r]);
            }
            chart.values.push_back(std::move(means));
            chart.errors.push_back(std::move(stds));
        }
        write_svg(chart, dir / ("lod_" + name + ".svg"));
    }
    std::ofstream out(dir / "lod.csv", std::ios::trunc);
    out << csv;
    if (!out) throw IoError("cannot write " + (dir / "lod.csv").string());
    std::printf("%s", csv.c_str());
    log_info("wrote " + (dir / "lod.csv").string() + " and one lod_<name>.svg per container");
}

struct MipmapOptions {
    std::string input;
    InputOptions in;
    std::size_t rank = 32;
    std::size_t levels = 4;
    std::string csv;
};

// Fig. 4.7: level L from the mipmapped global factors (row pairs averaged L times) and the
// global core, against a direct TA of the averaged data at the same rank.
void run_mipmap(const MipmapOptions& o) {
    auto source = open_input(o.input, o.in);
    const Tensor<float> volume = source->read_all();
    std::string csv = "level,dims,rank,rmse_mipmapped,rmse_direct,psnr_mipmapped_db,psnr_direct_db\n";
    std::printf("%-6s %-14s %5s %15s %12s %10s %10s\n", "level", "dims", "rank", "rmse_mipmapped", "rmse_direct", "psnr_mip", "psnr_dir");
    for (const MipmapRow& row : mipmap_study(volume.view(), o.rank, o.levels)) {
        const ErrorAccumulator &em = row.mipmapped, &ed = row.direct;
        const std::string dims = dims_to_string(row.dims);
        std::printf("%-6zu %-14s %5zu %15.6g %12.6g %10.2f %10.2f\n", row.level, dims.c_str(), row.rank, em.rmse(), ed.rmse(),
                    em.psnr_db(), ed.psnr_db());
        csv += fmt::format("{},{},{},{:.6g},{:.6g},{:.4f},{:.4f}\n", row.level, dims, row.rank, em.rmse(), ed.rmse(), em.psnr_db(),
                           ed.psnr_db());
    }
    if (!o.csv.empty()) {
        std::ofstream out(o.csv, std::ios::trunc);
        out << csv;
        if (!out) throw IoError("cannot write " + o.csv);
    }
}

struct StudyOptions {
    std::string input;
    InputOptions in;
    std::string output;
    std::string ta_ranks, bricked_ranks = "6,10,16", global_ranks = "16,24,32", zfp_rates = "0.25,0.5,1,2,4,8";
    std::string coded_steps = "0.0015,0.003,0.006,0.012,0.024,0.048,0.096", zfp_tolerances = "1e-3,3e-3,1e-2,3e-2,0.1,0.3";
    std::string global_coded_steps = coded_steps;
    std::string bounded_errors = "0,0.002,0.004,0.008,0.016,0.03,0.06";
    std::string wavelets = "haar,d4,cdf97";
    std::string ranks, range;
    std::size_t slice = std::size_t(-1);
};

std::vector<Wavelet> parse_wavelets(const std::string& text) {
    std::vector<Wavelet> out;
    std::stringstream in(text);
    for (std::string name; std::getline(in, name, ',');)
        if (!name.empty()) out.push_back(parse_wavelet(name));
    return out;
}

std::vector<double> parse_rates(const std::string& text, const std::string& what, bool zero_allowed = false) {
    std::vector<double> out;
    std::stringstream in(text);
    for (std::string item; std::getline(in, item, ',');) {
        if (item.empty()) continue;
        std::size_t used = 0;
        double v = 0;
        try {
            v = std::stod(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != item.size() || !(v > 0 || (zero_allowed && v == 0)))
            throw InvalidArgument(what + ": '" + item + "' is not a " + (zero_allowed ? "non-negative" : "positive") + " number");
        out.push_back(v);
    }
    return out;
}

std::vector<std::size_t> optional_sizes(const std::string& text, const std::string& what) {
    return text.empty() || text == "none" ? std::vector<std::size_t>{} : parse_size_list(text, what);
}

void run_rd(const StudyOptions& o) {
    auto source = open_input(o.input, o.in);
    RdOptions r;
    r.ta_ranks = optional_sizes(o.ta_ranks, "--ta-ranks");
    r.bricked_ranks = optional_sizes(o.bricked_ranks, "--bricked-ranks");
    r.global_ranks = optional_sizes(o.global_ranks, "--global-ranks");
    r.zfp_rates = o.zfp_rates == "none" ? std::vector<double>{} : parse_rates(o.zfp_rates, "--zfp-rates");
    r.coded_steps = o.coded_steps == "none" ? std::vector<double>{} : parse_rates(o.coded_steps, "--coded-steps");
    r.global_coded_steps =
        o.global_coded_steps == "none" ? std::vector<double>{} : parse_rates(o.global_coded_steps, "--global-coded-steps");
    r.zfp_tolerances = o.zfp_tolerances == "none" ? std::vector<double>{} : parse_rates(o.zfp_tolerances, "--zfp-tolerances");
    r.bounded_errors =
        o.bounded_errors == "none" ? std::vector<double>{} : parse_rates(o.bounded_errors, "--bounded-errors", true);
    r.wavelets = o.wavelets == "none" ? std::vector<Wavelet>{} : parse_wavelets(o.wavelets);
    const TemporaryDirectory scratch("tamr_rd_");
    r.scratch = scratch.path();
    r.progress = [](const std::string& step) { log_info("rd: " + step); };
    const auto points = rd_study(*source, r);
    write_rd(points, o.output, std::filesystem::path(o.input).filename().string());
    std::printf("%-20s %-8s %14s %12s %12s %9s\n", "method", "param", "bits_per_voxel", "nnc", "rmse", "psnr_db");
    for (const RdPoint& p : points)
        std::printf("%-20s %-8s %14.4f %12llu %12.6g %9.2f\n", p.method.c_str(), p.param.c_str(), p.bits_per_voxel,
                    static_cast<unsigned long long>(p.nnc), p.rmse, p.psnr_db);
    log_info("wrote " + (std::filesystem::path(o.output) / "rd.csv").string() + ", rd_rmse_nnc.svg and rd_psnr_bpv.svg");
}

std::optional<std::pair<double, double>> parse_range(const std::string& text) {
    if (text.empty()) return std::nullopt;
    const auto comma = text.find(',');
    try {
        if (comma != std::string::npos) {
            std::size_t a = 0, b = 0;
            const double lo = std::stod(text.substr(0, comma), &a), hi = std::stod(text.substr(comma + 1), &b);
            if (a == comma && b == text.size() - comma - 1 && lo <= hi) return std::pair{lo, hi};
        }
    } catch (const std::exception&) {
    }
    throw InvalidArgument("--feature-range: '" + text + "' is not lo,hi with lo <= hi");
}

void run_features(const StudyOptions& o) {
    auto source = open_input(o.input, o.in);
    FeatureOptions f;
    if (!o.ranks.empty()) f.ranks = parse_size_list(o.ranks, "--ranks");
    f.wavelets = parse_wavelets(o.wavelets);
    f.range = parse_range(o.range);
    if (o.slice != std::size_t(-1)) f.slice = o.slice;
    const Tensor<float> volume = source->read_all();
    const auto panels = feature_study(volume.view(), f, o.output);
    std::printf("%-10s %5s %10s %12s %14s\n", "method", "rank", "nnc", "rmse", "feature_rmse");
    for (const FeaturePanel& p : panels)
        std::printf("%-10s %5zu %10llu %12.6g %14.6g\n", p.method.c_str(), p.rank, static_cast<unsigned long long>(p.nnc), p.rmse,
                    p.feature_rmse);
    log_info("wrote " + (std::filesystem::path(o.output) / "features.md").string() + " with its PNG panels");
}

void run_truncation(const StudyOptions& o) {
    auto source = open_input(o.input, o.in);
    const Tensor<float> volume = source->read_all();
    const auto rows = truncation_study(volume.view(), o.ranks.empty() ? std::vector<std::size_t>{} : parse_size_list(o.ranks, "--ranks"),
                                       o.output);
    std::printf("%5s %16s %12s\n", "rank", "rmse_truncated", "rmse_direct");
    for (const TruncationRow& r : rows) std::printf("%5zu %16.6g %12.6g\n", r.rank, r.rmse_truncated, r.rmse_direct);
    log_info("wrote " + (std::filesystem::path(o.output) / "truncation.md").string() + " with its PNG panels");
}

}  // namespace

void add_eval_command(CLI::App& app) {
    CLI::App* eval = app.add_subcommand("eval", "Evaluation studies: quantization, levels, lod, mipmap, rd, features, truncation");
    eval->require_subcommand(1);
    auto o = std::make_shared<QuantizationOptions>();
    CLI::App* q = eval->add_subcommand("quantization", "Error and size of each quantization setting (thesis Sec. 5.2.3, Fig. 5.3)");
    q->add_option("input", o->input, "Volume file (any supported format)")->required();
    add_input_options(*q, o->in);
    q->add_option("-o,--output", o->output, "Directory for quantization.csv and quantization.svg")->required();
    q->add_option("--scheme", o->schemes, "Settings to compare (repeatable; default: the thesis's grid + scale-aware)");
    q->add_flag("--no-whole", o->no_whole, "Skip the whole-volume rank-(I/2) model");
    q->add_flag("--no-bricked", o->no_bricked, "Skip the bricked model");
    q->add_option("--brick", o->brick, "Brick edge of the bricked layout")->check(CLI::Range(4, 256))->capture_default_str();
    q->add_option("--rank", o->rank, "Rank per brick of the bricked layout")->check(CLI::Range(1, 256))->capture_default_str();
    q->callback([o] { run_quantization(*o); });

    auto l = std::make_shared<LevelsOptions>();
    CLI::App* lv = eval->add_subcommand("levels", "PSNR of a .tamr's levels and ranks against the (averaged) original");
    lv->add_option("container", l->container, ".tamr container")->required();
    lv->add_option("input", l->input, "The original volume")->required();
    add_input_options(*lv, l->in);
    lv->add_option("--ranks", l->ranks, "Ranks to extract at")->capture_default_str();
    lv->add_option("--levels", l->levels, "Levels 0..N-1 to compare")->capture_default_str();
    lv->add_option("--csv", l->csv, "Also write the table as CSV");
    lv->callback([l] { run_levels(*l); });

    auto d = std::make_shared<LodOptions>();
    CLI::App* lod = eval->add_subcommand("lod", "Mean +- std of the brick LOD errors per level and rank of model-2 containers (Fig. 6.9)");
    lod->add_option("containers", d->containers, "Model-2 .tamr containers")->required();
    lod->add_option("-o,--output", d->output, "Directory for lod.csv and lod_<name>.svg")->required();
    lod->callback([d] { run_lod(*d); });

    auto m = std::make_shared<MipmapOptions>();
    CLI::App* mip = eval->add_subcommand(
        "mipmap", "Levels from mipmapped global factors vs a direct TA of the averaged data, RMSE (Fig. 4.7)");
    mip->add_option("input", m->input, "Volume file (read into memory)")->required();
    add_input_options(*mip, m->in);
    mip->add_option("--rank", m->rank, "Rank per mode")->check(CLI::Range(1, 512))->capture_default_str();
    mip->add_option("--levels", m->levels, "Levels 0..N-1")->check(CLI::Range(1, 12))->capture_default_str();
    mip->add_option("--csv", m->csv, "Also write the table as CSV");
    mip->callback([m] { run_mipmap(*m); });

    auto rd = std::make_shared<StudyOptions>();
    CLI::App* r = eval->add_subcommand(
        "rd", "Rate-distortion of TA, tamr's models, wavelets at equal NNC and ZFP: rd.csv and two charts (Fig. 6.7)");
    r->add_option("input", rd->input, "Volume file (read into memory)")->required();
    add_input_options(*r, rd->in);
    r->add_option("-o,--output", rd->output, "Directory for rd.csv, rd_rmse_nnc.svg, rd_psnr_bpv.svg")->required();
    r->add_option("--ta-ranks", rd->ta_ranks, "Whole-volume TA ranks (default 8,16,32,64 up to the dims); the wavelets match their NNC");
    r->add_option("--bricked-ranks", rd->bricked_ranks, "Model-1 ranks as stored, or none")->capture_default_str();
    r->add_option("--global-ranks", rd->global_ranks, "Model-2 ranks as stored, or none")->capture_default_str();
    r->add_option("--wavelets", rd->wavelets, "haar,d4,cdf97 or a subset, or none")->capture_default_str();
    r->add_option("--zfp-rates", rd->zfp_rates, "ZFP fixed rates in bits per value, or none")->capture_default_str();
    r->add_option("--coded-steps", rd->coded_steps,
                  "Model 1 rate–distortion mode (44^3 bricks, as tamr compress --step): core steps as fractions of the value range, or none")
        ->capture_default_str();
    r->add_option("--global-coded-steps", rd->global_coded_steps,
                  "Model 2 rate–distortion mode (64 inner, border 2, full-rank bases): core steps as fractions of the value "
                  "range, or none")
        ->capture_default_str();
    r->add_option("--zfp-tolerances", rd->zfp_tolerances,
                  "ZFP fixed accuracy: error tolerances as fractions of the value range, or none")
        ->capture_default_str();
    r->add_option("--bounded-errors", rd->bounded_errors,
                  "tamr's error-bounded mode, both models (tamr compress --max-error E, its step search included): bounds "
                  "as fractions of the value range (integer volumes: rounded down, 0 lossless), or none")
        ->capture_default_str();
    r->callback([rd] { run_rd(*rd); });

    auto fe = std::make_shared<StudyOptions>();
    CLI::App* f = eval->add_subcommand("features", "Slices and MIPs of TA at several ranks and wavelets at equal NNC (Figs. 6.4-6.6)");
    f->add_option("input", fe->input, "Volume file (read into memory), e.g. synthetic:dental:256,256,256")->required();
    add_input_options(*f, fe->in);
    f->add_option("-o,--output", fe->output, "Directory for the PNG panels, features.csv and features.md")->required();
    f->add_option("--ranks", fe->ranks, "TA ranks (default 128,64,32,16)");
    f->add_option("--wavelets", fe->wavelets, "haar,d4,cdf97 or a subset")->capture_default_str();
    f->add_option("--feature-range", fe->range, "lo,hi: the feature's values (default: the top quarter of the range)");
    f->add_option("--slice", fe->slice, "z of the slice panels (default: the middle)");
    f->callback([fe] { run_features(*fe); });

    auto tr = std::make_shared<StudyOptions>();
    CLI::App* t = eval->add_subcommand("truncation", "Progressive truncation of a rank-(I/2) TA against direct decompositions (Fig. 6.2)");
    t->add_option("input", tr->input, "Volume file (read into memory)")->required();
    add_input_options(*t, tr->in);
    t->add_option("-o,--output", tr->output, "Directory for truncation.csv, truncation.md and slices")->required();
    t->add_option("--ranks", tr->ranks, "Ranks (default I/4, I/8, ... down to 4)");
    t->callback([tr] { run_truncation(*tr); });
}

}  // namespace tamr::cli
