#pragma once
// Helpers shared by the tamr subcommands: argument parsing into library types, and the error
// figures every command reports. Thin: no algorithm lives here.

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tamr/tensor/tensor.hpp"
#include "tamr/volume/open_volume.hpp"

namespace CLI {
class App;
}

namespace tamr {
class Communicator;
}

namespace tamr::cli {

/// "256,256,108" -> {256, 256, 108}; throws InvalidArgument naming `what` on anything else
/// (empty fields, non-numbers, and zero unless `allow_zero`).
std::vector<std::size_t> parse_size_list(const std::string& text, const std::string& what, bool allow_zero = false);


/// How every command takes its INPUT volume: a path; raw files need --dims and --type.
struct InputOptions {
    std::string dims;
    std::string type;
    std::size_t header = 0;
    bool big_endian = false;
    std::string nonfinite = "error";
};
/// Adds --dims, --type (or `type_flag`), --header, --big-endian and --nonfinite to a subcommand.
void add_input_options(CLI::App& command, InputOptions& options, const std::string& type_flag = "--type");
/// Opens INPUT with those options (any format of open_volume).
std::unique_ptr<VolumeSource> open_input(const std::string& spec, const InputOptions& options);

/// "x0,y0,z0,x1,y1,z1" -> Box; throws InvalidArgument unless 6 integers with begin < end.
Box parse_box(const std::string& text);

/// "WIDTHxHEIGHT", each in [1, 16384]. Throws InvalidArgument naming `what`.
std::pair<std::size_t, std::size_t> parse_image_size(const std::string& text, const std::string& what);
/// "512MiB", "2GiB", "1.5GB", "300000000": bytes (B, KiB, MiB, GiB, KB, MB, GB). Throws
/// InvalidArgument naming `what`.
std::size_t parse_bytes(const std::string& text, const std::string& what);

/// A directory under the system's temporary directory, "<prefix><pid>", removed with its
/// contents when the object goes (the demo's and the benchmarks' scratch space).
class TemporaryDirectory {
public:
    explicit TemporaryDirectory(const std::string& prefix);
    ~TemporaryDirectory();
    TemporaryDirectory(const TemporaryDirectory&) = delete;
    TemporaryDirectory& operator=(const TemporaryDirectory&) = delete;
    const std::filesystem::path& path() const { return path_; }

private:
    std::filesystem::path path_;
};

/// Adds to every option of `app` and its subcommands, by the option's value type: unsigned
/// counts refuse a sign ("-1" would wrap to 2^64 - 1) and an empty value, signed integers an
/// empty value, floating-point values and the comma-separated fields of text values anything
/// that reads as a non-finite number (nan, inf, 1e999). Call once, after every option is added.
void refuse_malformed_numbers(CLI::App& app);


/// `text` with its line breaks replaced by "; ": every error is one line on stderr.
std::string one_line(const std::string& text);

/// Throws InvalidArgument unless `output` differs from every path of `inputs`, also through
/// links, hard links and relative spellings (a command must never write over what it reads).
/// Inputs that do not name an existing file (synthetic:..., FILE.h5:/dataset is reduced to
/// FILE) are skipped.
void refuse_output_over_input(const std::string& output, const std::vector<std::string>& inputs);

/// JSON for an error figure that may be infinite (a perfect reconstruction has PSNR +inf).
nlohmann::json json_number(double value);

/// The group this process belongs to when a launcher (mpirun, srun) started it with MPI, else
/// nullptr (main.cpp sets it; tamr compress builds with it, docs/cluster.md).
Communicator* launch_communicator();
void set_launch_communicator(Communicator* comm);

}  // namespace tamr::cli
