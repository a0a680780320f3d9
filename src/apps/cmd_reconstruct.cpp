// tamr reconstruct: a model file back to a raw volume, optionally at lower ranks.

#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/timer.hpp"
#include "tamr/tucker/model_io.hpp"
#include "tamr/tucker/reconstruct.hpp"
#include "tamr/volume/raw.hpp"

namespace tamr::cli {

namespace {

struct ReconstructOptions {
    std::string model;
    std::string rank;
    std::string type;
    std::string output;
};

void run_reconstruct(const ReconstructOptions& o) {
    refuse_output_over_input(o.output, {o.model});
    Stopwatch watch;
    ModelFile file = read_model(o.model);
    const DType type = o.type.empty() ? file.source_type : parse_dtype(o.type);
    Tensor<float> volume;
    nlohmann::json out;
    if (file.kind == ModelKind::tucker) {
        std::vector<std::size_t> ranks;
        const Shape stored = file.tucker.ranks();
        if (!o.rank.empty()) {
            ranks = parse_size_list(o.rank, "--rank");
            if (ranks.size() == 1) ranks.assign(stored.order(), ranks[0]);
            if (ranks.size() != stored.order())
                throw InvalidArgument(fmt::format("--rank gives {} ranks for an order-{} model", ranks.size(), stored.order()));
            for (std::size_t n = 0; n < ranks.size(); ++n)
                if (ranks[n] > stored[n])
                    throw InvalidArgument(fmt::format("--rank {} of mode {} exceeds the stored rank {}", ranks[n], n + 1, stored[n]));
            file.tucker = file.tucker.truncated(ranks);
        }
        volume = reconstruct(file.tucker);
        const Shape r = file.tucker.ranks();
        out["ranks"] = std::vector<std::size_t>(r.dims().begin(), r.dims().end());
    } else {
        if (!o.rank.empty()) throw InvalidArgument("--rank applies to Tucker models, this is a CP model");
        volume = reconstruct(file.cp);
        out["ranks"] = std::vector<std::size_t>{file.cp.rank()};
    }
    write_raw(o.output, volume.view(), type);
    const Shape dims = volume.shape();
    out["dims"] = std::vector<std::size_t>(dims.dims().begin(), dims.dims().end());
    out["type"] = std::string(dtype_name(type));
    out["output"] = o.output;
    out["seconds"] = watch.seconds();
    std::printf("%s\n", out.dump(2).c_str());
}

}  // namespace

void add_reconstruct_command(CLI::App& app) {
    auto o = std::make_shared<ReconstructOptions>();
    CLI::App* cmd = app.add_subcommand("reconstruct", "Reconstruct a model written by 'tamr decompose -o'");
    cmd->add_option("model", o->model, "Model file")->required()->check(CLI::ExistingFile);
    cmd->add_option("--rank", o->rank, "Truncate to K (every mode) or K1,K2,K3 <= the stored ranks (Sec. 3.5)");
    cmd->add_option("--type", o->type, "Output sample type (default: the decomposed volume's type)");
    cmd->add_option("-o,--output", o->output, "Raw output file")->required();
    cmd->callback([o] { run_reconstruct(*o); });
}

}  // namespace tamr::cli
