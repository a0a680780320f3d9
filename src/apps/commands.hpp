#pragma once
// Each subcommand registers its options and callback on the top-level CLI11 app.

namespace CLI {
class App;
}

namespace tamr::cli {

void add_decompose_command(CLI::App& app);
void add_reconstruct_command(CLI::App& app);
void add_demo_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_convert_command(CLI::App& app);
void add_eval_command(CLI::App& app);
void add_synth_command(CLI::App& app);
void add_compress_command(CLI::App& app);
void add_extract_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_render_command(CLI::App& app);
void add_view_command(CLI::App& app);

}  // namespace tamr::cli
