#pragma once
// Runs the tamr executable of this build (TAMR_EXECUTABLE) as a user would, under `timeout` (a
// hang is exit 124, not a stuck test), with stdout and stderr captured through files in `dir`.
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "support/temp_dir.hpp"

namespace tamr::test {

struct CliOutcome {
    int status = -1;  ///< exit status; 1000 when the process did not exit normally
    std::string out, err;
};

inline CliOutcome run_tamr(const std::filesystem::path& dir, const std::string& args, int timeout_seconds = 60) {
    const auto out = dir / "stdout", err = dir / "stderr";
    const std::string command = "timeout " + std::to_string(timeout_seconds) + " " + std::string(TAMR_EXECUTABLE) + " " + args +
                                " >" + out.string() + " 2>" + err.string();
    const int raw = std::system(command.c_str());
    CliOutcome r;
    r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 1000;
    r.out = read_bytes(out);
    r.err = read_bytes(err);
    return r;
}

}  // namespace tamr::test
