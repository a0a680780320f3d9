// tamr decompose: one Tucker or CP decomposition of a raw volume, figures as JSON on stdout.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "tamr/eval/metrics.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/tucker/cp_als.hpp"
#include "tamr/tucker/hooi.hpp"
#include "tamr/tucker/hosvd.hpp"
#include "tamr/tucker/model_io.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr::cli {

namespace {

struct DecomposeOptions {
    std::string input;
    InputOptions in;
    std::string rank;
    double error = 0;
    std::string method = "hooi";
    std::size_t iterations = 0;  // 0: the method's default
    std::string init = "random";
    std::string solver = "eig";
    std::uint64_t seed = 1;
    std::string output;
};

std::vector<std::size_t> expand_ranks(const std::vector<std::size_t>& ranks, const Shape& dims) {
    if (ranks.size() == 1) return std::vector<std::size_t>(dims.order(), ranks[0]);
    if (ranks.size() != dims.order())
        throw InvalidArgument(fmt::format("--rank gives {} ranks for {} dims", ranks.size(), dims.order()));
    return ranks;
}

void run_decompose(const DecomposeOptions& o) {
    if (!o.output.empty()) refuse_output_over_input(o.output, {o.input});
    Stopwatch total;
    PhaseTimes times;
    Stopwatch open_watch;
    std::unique_ptr<VolumeSource> source = open_input(o.input, o.in);
    const Shape dims{source->dims()[0], source->dims()[1], source->dims()[2]};
    const DType type = source->info().dtype;
    const bool by_error = o.error != 0;
    if (by_error == !o.rank.empty())
        throw InvalidArgument("give exactly one of --rank and --error");
    if (by_error && !(o.error > 0 && o.error < 1))
        throw InvalidArgument(fmt::format("--error {} outside (0, 1)", o.error));
    if (by_error && o.method == "cp") throw InvalidArgument("--error is not available for --method cp; give --rank");
    std::vector<std::size_t> ranks;
    if (!by_error) {
        ranks = parse_size_list(o.rank, "--rank");
        if (o.method == "cp") {
            if (ranks.size() != 1) throw InvalidArgument("--method cp takes one rank R");
        } else {
            ranks = expand_ranks(ranks, dims);
            check_ranks(dims, ranks);
        }
    }
    const ModeSolver solver = o.solver == "svd" ? ModeSolver::svd : ModeSolver::eig;
    const Init init = o.init == "hosvd" ? Init::hosvd : Init::random;

    Tensor<float> volume;
    {
        log_info(fmt::format("reading {} ({} {}, {})", o.input, dims.to_string(), dtype_name(type), source->info().format));
        volume = source->read_all();
        times.add("read", open_watch.seconds());
    }
    // With --error, ST-HOSVD picks the ranks; it is the result for --method sthosvd, and the
    // other methods start again from those ranks.
    TuckerModel<float> by_error_model;
    if (by_error) {
        PhaseTimes rank_times;
        by_error_model = st_hosvd_for_error<float>(volume.view(), o.error, &rank_times);
        const Shape r = by_error_model.ranks();
        ranks.assign(r.dims().begin(), r.dims().end());
        if (o.method == "sthosvd")
            times.merge(rank_times);
        else
            times.add("rank_selection", rank_times.get("gram") + rank_times.get("eig") + rank_times.get("ttm"));
        log_info(fmt::format("ranks for relative error {}: {}", o.error, r.to_string()));
    }

    ModelFile file;
    file.source_type = type;
    std::vector<double> fits;
    Tensor<float> approximation;
    auto progress = [](std::size_t it, double fit) { log_info(fmt::format("iteration {}: fit {:.6f}", it, fit)); };
    log_info(fmt::format("{} of {} at ranks {}", o.method, dims.to_string(), Shape(ranks).to_string()));
    if (o.method == "hosvd" || o.method == "hoeigs") {
        file.tucker = hosvd<float>(volume.view(), ranks, o.method == "hoeigs" ? ModeSolver::eig : ModeSolver::svd, &times);
    } else if (o.method == "sthosvd") {
        file.tucker = by_error ? std::move(by_error_model) : st_hosvd<float>(volume.view(), ranks, solver, &times);
    } else if (o.method == "hooi") {
        HooiOptions options;
        options.init = init;
        options.solver = solver;
        options.seed = o.seed;
        if (o.iterations) options.max_iterations = o.iterations;
        options.on_iteration = progress;
        HooiResult<float> r = hooi<float>(volume.view(), ranks, options);
        file.tucker = std::move(r.model);
        fits = r.fits;
        times.merge(r.times);
    } else if (o.method == "cp") {
        CpOptions options;
        options.init = init;
        options.seed = o.seed;
        if (o.iterations) options.max_iterations = o.iterations;
        options.on_iteration = progress;
        CpResult<float> r = cp_als<float>(volume.view(), ranks[0], options);
        file.kind = ModelKind::cp;
        file.cp = std::move(r.model);
        fits = r.fits;
        times.merge(r.times);
    }
    {
        ScopedPhase p(&times, "reconstruct");
        approximation = file.kind == ModelKind::cp ? reconstruct(file.cp) : reconstruct(file.tucker);
    }
    const ErrorAccumulator figures = compare(volume.view(), approximation.view());
    file.value_min = figures.value_min();
    file.value_max = figures.value_max();
    if (!o.output.empty()) {
        ScopedPhase p(&times, "write");
        write_model(o.output, file);
    }

    nlohmann::json out;
    out["input"] = o.input;
    out["dims"] = std::vector<std::size_t>(dims.dims().begin(), dims.dims().end());
    out["type"] = std::string(dtype_name(type));
    out["method"] = o.method;
    if (file.kind == ModelKind::cp) {
        out["ranks"] = std::vector<std::size_t>{file.cp.rank()};
    } else {
        const Shape r = file.tucker.ranks();
        out["ranks"] = std::vector<std::size_t>(r.dims().begin(), r.dims().end());
    }
    const std::size_t nnc = file.kind == ModelKind::cp ? file.cp.nnc() : file.tucker.nnc();
    // The fit of the reconstruction itself; the ALS's own estimates (Eq. D.2, which loses
    // digits to cancellation near fit 1 in float) are listed per iteration.
    out["fit"] = 1.0 - figures.relative_error();
    out["fits"] = fits;
    out["iterations"] = fits.size();
    out["relative_error"] = figures.relative_error();
    out["rmse"] = figures.rmse();
    out["psnr_db"] = json_number(figures.psnr_db());
    out["value_range"] = {figures.value_min(), figures.value_max()};
    out["nnc"] = nnc;
    out["compression_ratio"] = static_cast<double>(dims.numel()) / static_cast<double>(nnc);
    if (!o.output.empty()) out["output"] = o.output;
    nlohmann::json seconds;
    double ttm = times.get("ttm") + times.get("ttm_critical") + times.get("ttm_other");
    seconds["ttm"] = ttm;
    for (const char* phase : {"read", "gram", "eig", "svd", "unfold", "core", "init", "mttkrp", "solve",
                              "rank_selection", "ttm_critical", "ttm_other", "reconstruct", "write"})
        if (times.all().count(phase)) seconds[phase] = times.get(phase);
    seconds["total"] = total.seconds();
    out["seconds"] = seconds;
    std::printf("%s\n", out.dump(2).c_str());
}

}  // namespace

void add_decompose_command(CLI::App& app) {
    auto o = std::make_shared<DecomposeOptions>();
    CLI::App* cmd = app.add_subcommand("decompose", "Decompose a volume into a Tucker or CP model; figures as JSON on stdout");
    cmd->add_option("input", o->input, "Volume: .nrrd .nhdr .nii(.gz) .mha .mhd .tif, a TIFF directory, FILE.h5:/dataset, or raw")
        ->required();
    add_input_options(*cmd, o->in);
    cmd->add_option("--rank", o->rank, "Ranks: R for every mode, or R1,R2,R3 (CP: one R)");
    cmd->add_option("--error", o->error, "Relative error target in (0,1): ranks chosen by ST-HOSVD");
    cmd->add_option("--method", o->method, "hosvd | hoeigs | sthosvd | hooi | cp")
        ->check(CLI::IsMember({"hosvd", "hoeigs", "sthosvd", "hooi", "cp"}))
        ->capture_default_str();
    cmd->add_option("--iterations", o->iterations, "Maximum ALS iterations (HOOI: 10, CP: 100)");
    cmd->add_option("--init", o->init, "ALS initialization: random | hosvd")
        ->check(CLI::IsMember({"random", "hosvd"}))
        ->capture_default_str();
    cmd->add_option("--solver", o->solver, "Per-mode basis for HOOI/ST-HOSVD: eig (HOEIGS) | svd")
        ->check(CLI::IsMember({"eig", "svd"}))
        ->capture_default_str();
    cmd->add_option("--seed", o->seed, "Seed of the random initialization")->capture_default_str();
    cmd->add_option("-o,--output", o->output, "Write the model to this file (docs/model_format.md)");
    cmd->callback([o] { run_decompose(*o); });
}

}  // namespace tamr::cli
