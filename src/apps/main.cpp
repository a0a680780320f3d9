// tamr: compress, explore and evaluate large volumes as multiresolution Tucker models.
// The CLI is thin: it parses options, calls the library and turns errors into one line on
// stderr and a non-zero exit status below 128.

#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstring>
#include <memory>
#include <new>

#include "cli_common.hpp"
#include "commands.hpp"
#include "tamr/core/error.hpp"
#include "tamr/core/log.hpp"
#include "tamr/config.hpp"
#include "tamr/core/communicator.hpp"
#include "tamr/core/version.hpp"
#include "tamr/tensor/blas_kernel.hpp"
#if TAMR_WITH_MPI
#include "tamr/mpi/mpi_session.hpp"
#endif

namespace {

int run(int argc, char** argv);

// The command of a command line: its first word that is not an option (tamr's own options are
// flags).
const char* command_of(int argc, char** argv) {
    for (int i = 1; i < argc; ++i)
        if (argv[i][0] != '-') return argv[i];
    return "";
}

}  // namespace

int main(int argc, char** argv) {
    // Before MPI starts: it may re-execute the program (OpenBLAS's kernel, its threads).
    tamr::prepare_blas(argv);
#if TAMR_WITH_MPI
    // Under mpirun or srun: every rank runs this main; rank 0 prints, a failing rank ends the job.
    if (tamr::MpiSession::launched()) {
        std::unique_ptr<tamr::MpiSession> mpi;
        try {
            mpi = std::make_unique<tamr::MpiSession>(&argc, &argv);
        } catch (const tamr::Error& e) {
            std::fprintf(stderr, "tamr: error: %s\n", e.what());
            return 2;
        }
        tamr::Communicator& world = mpi->world();
        const int rank = world.rank(), size = world.size();
        if (size > 1 && std::strcmp(command_of(argc, argv), "compress") != 0) {
            if (rank == 0)
                std::fprintf(stderr, "tamr: error: tamr %s runs as one process; of the commands only tamr compress is "
                             "distributed (mpirun -np 1, or no mpirun, for the others)\n", command_of(argc, argv));
            return 2;
        }
        if (rank > 0 && !std::freopen("/dev/null", "w", stdout)) return 4;
        tamr::cli::set_launch_communicator(&world);
        const int code = run(argc, argv);
        if (code != 0 && size > 1) {
            std::fprintf(stderr, "tamr: rank %d of %d failed: ending the job\n", rank, size);
            tamr::MpiSession::abort(code);
        }
        return code;
    }
#endif
    return run(argc, argv);
}

namespace {

int run(int argc, char** argv) {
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
    // Ranks other than 0 of a distributed build keep quiet: one progress display per job.
    const tamr::Communicator* group = tamr::cli::launch_communicator();
    const bool follower = group && group->rank() > 0;
    // Which rank says it, when several may.
    const std::string error = group && group->size() > 1 ? "tamr: error (rank " + std::to_string(group->rank()) + " of " +
                                                               std::to_string(group->size()) + "): "
                                                         : "tamr: error: ";
    app.parse_complete_callback([&] { tamr::set_log_level(quiet || follower ? tamr::LogLevel::quiet : tamr::LogLevel::info); });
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
        std::fprintf(stderr, "%s%s\n", error.c_str(), tamr::cli::one_line(e.what()).c_str());
        return 2;
    } catch (const tamr::Error& e) {
        std::fprintf(stderr, "%s%s\n", error.c_str(), tamr::cli::one_line(e.what()).c_str());
        return 2;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "%sout of memory\n", error.c_str());
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s%s\n", error.c_str(), tamr::cli::one_line(e.what()).c_str());
        return 4;
    }
    return 0;
}

}  // namespace
