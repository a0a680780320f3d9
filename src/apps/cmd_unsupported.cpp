// The commands of components this build was configured without: each is listed in --help and
// says which CMake option builds it, instead of CLI11's "unknown command".
#include <CLI/CLI.hpp>

#include "commands.hpp"
#include "tamr/config.hpp"
#include "tamr/core/error.hpp"

namespace tamr::cli {

namespace {

// `options`: what configures the component in, e.g. "-DTAMR_WITH_GL=ON".
[[maybe_unused]] void add_unsupported(CLI::App& app, const char* name, const char* what, const std::string& options) {
    CLI::App* cmd = app.add_subcommand(name, std::string(what) + " (not in this build: " + options + ")");
    // Whatever follows is this command's: taken, not parsed.
    cmd->fallthrough(false);
    cmd->allow_extras();
    cmd->prefix_command();
    const std::string message = std::string("tamr ") + name + " needs a tamr built with " + options;
    cmd->callback([message] { throw Unsupported(message); });
}

}  // namespace

#if !TAMR_WITH_GL
void add_render_command(CLI::App& app) {
    add_unsupported(app, "render", "Ray cast a .tamr (or a volume) to a PNG", "-DTAMR_WITH_GL=ON");
    add_unsupported(app, "slice", "A 2-D section of a .tamr (or a volume) as a PNG", "-DTAMR_WITH_GL=ON");
}
#endif
#if !TAMR_WITH_VIEWER
void add_view_command(CLI::App& app) {
    add_unsupported(app, "view", "Explore a container interactively",
                    TAMR_WITH_GL ? "-DTAMR_WITH_VIEWER=ON" : "-DTAMR_WITH_GL=ON -DTAMR_WITH_VIEWER=ON");
}
#endif

}  // namespace tamr::cli
