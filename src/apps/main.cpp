// tamr: compress, explore and evaluate large volumes as multiresolution Tucker models.
// The CLI is thin: it parses options, calls the library and turns errors into one line on
// stderr and a non-zero exit status below 128.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <new>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/core/version.hpp"
#include "tamr/tensor/blas_kernel.hpp"

int main(int argc, char** argv) {
    tamr::select_blas_kernel(argv);
    CLI::App app{
        "tamr - tensor-approximation multiresolution volumes.\n"
        "Reads scalar volumes (raw, NRRD, NIfTI, MetaImage, TIFF, HDF5), decomposes them into\n"
        "Tucker/CP models (HOSVD, HOEIGS, ST-HOSVD, HOOI, CP-ALS) and reconstructs them.\n"
        "Run 'tamr <command> --help' for a command's options."};
    app.set_version_flag("--version", std::string("tamr ") + tamr::kVersion);
    bool quiet = false;
    app.add_flag("-q,--quiet", quiet, "No progress messages on stderr");
    app.require_subcommand(1);
    // -q/--quiet anywhere on the line, also after the subcommand (inherited by subcommands).
    app.fallthrough();
    app.parse_complete_callback([&] { tamr::set_log_level(quiet ? tamr::LogLevel::quiet : tamr::LogLevel::info); });
    tamr::cli::add_decompose_command(app);
    tamr::cli::add_reconstruct_command(app);
    tamr::cli::add_demo_command(app);
    tamr::cli::add_info_command(app);
    tamr::cli::add_convert_command(app);
    tamr::cli::add_eval_command(app);
    tamr::cli::add_synth_command(app);
    tamr::cli::add_compress_command(app);
    tamr::cli::add_extract_command(app);
    tamr::cli::add_bench_command(app);
    tamr::cli::add_render_command(app);
    tamr::cli::add_view_command(app);
    tamr::cli::refuse_malformed_numbers(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        // --help and --version are "errors" of status 0: printed as CLI11 prints them.
        if (e.get_exit_code() == 0) return app.exit(e);
        std::fprintf(stderr, "tamr: error: %s\n", tamr::cli::one_line(e.what()).c_str());
        return 2;
    } catch (const tamr::Error& e) {
        std::fprintf(stderr, "tamr: error: %s\n", tamr::cli::one_line(e.what()).c_str());
        return 2;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "tamr: error: out of memory\n");
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "tamr: error: %s\n", tamr::cli::one_line(e.what()).c_str());
        return 4;
    }
    return 0;
}
