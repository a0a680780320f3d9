#include "cli_common.hpp"

#include <CLI/CLI.hpp>
#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <cmath>
#include <limits>

#include "tamr/core/error.hpp"

namespace tamr::cli {

std::vector<std::size_t> parse_size_list(const std::string& text, const std::string& what, bool allow_zero) {
    std::vector<std::size_t> values;
    std::size_t start = 0;
    while (start <= text.size()) {
        const std::size_t end = std::min(text.find(',', start), text.size());
        const std::string field = text.substr(start, end - start);
        std::size_t value = 0;
        const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), value);
        if (field.empty() || ec != std::errc() || ptr != field.data() + field.size())
            throw InvalidArgument(what + " '" + text + "': '" + field + "' is not a " +
                                  (allow_zero ? "non-negative" : "positive") + " integer");
        if (value == 0 && !allow_zero) throw InvalidArgument(what + " '" + text + "': zero is not allowed");
        values.push_back(value);
        start = end + 1;
    }
    return values;
}

void add_input_options(CLI::App& command, InputOptions& options, const std::string& type_flag) {
    command.add_option("--dims", options.dims, "Raw input: dims X,Y,Z");
    command.add_option(type_flag, options.type, "Raw input: sample type u8 i8 u16 i16 u32 i32 f32 f64");
    command.add_option("--header", options.header, "Raw input: bytes to skip before the samples");
    command.add_flag("--big-endian", options.big_endian, "Raw input: samples are big endian");
    command.add_option("--nonfinite", options.nonfinite, "NaN/Inf in float input: error | zero | clamp")
        ->check(CLI::IsMember({"error", "zero", "clamp"}))
        ->capture_default_str();
}

std::unique_ptr<VolumeSource> open_input(const std::string& spec, const InputOptions& options) {
    OpenOptions open;
    if (!options.dims.empty()) {
        const auto d = parse_size_list(options.dims, "--dims");
        if (d.size() != 3) throw InvalidArgument("--dims '" + options.dims + "' must be X,Y,Z");
        open.dims = Dims3{d[0], d[1], d[2]};
    }
    if (!options.type.empty()) open.dtype = parse_dtype(options.type);
    open.header_bytes = options.header;
    open.big_endian = options.big_endian;
    open.nonfinite = options.nonfinite == "zero" ? NonFinite::zero
                     : options.nonfinite == "clamp" ? NonFinite::clamp
                                                    : NonFinite::error;
    return open_volume(spec, open);
}

Box parse_box(const std::string& text) {
    const std::vector<std::size_t> v = parse_size_list(text, "--box", true);
    if (v.size() != 6) throw InvalidArgument("--box '" + text + "' must be x0,y0,z0,x1,y1,z1");
    Box box{{v[0], v[1], v[2]}, {v[3], v[4], v[5]}};
    for (std::size_t n = 0; n < 3; ++n)
        if (box.begin[n] >= box.end[n]) throw InvalidArgument("--box '" + text + "' is empty along axis " + std::to_string(n + 1));
    return box;
}

namespace {

// A whole field that strtod reads as NaN or ±Inf (also an overflow such as 1e999).
bool non_finite_number(const std::string& field) {
    if (field.empty()) return false;
    char* end = nullptr;
    const double v = std::strtod(field.c_str(), &end);
    return end == field.c_str() + field.size() && !std::isfinite(v);
}

bool starts_with(const std::string& s, const char* prefix) { return s.rfind(prefix, 0) == 0; }

void add_number_checks(CLI::App& app) {
    for (CLI::Option* option : app.get_options()) {
        const std::string type = option->get_type_name();
        const std::string name = option->get_name();
        // File names are names, whatever they spell.
        const bool path = option->get_positional() || name == "--output";
        if (starts_with(type, "UINT")) {
            option->check(CLI::Validator(
                [](std::string& value) -> std::string {
                    if (value.empty()) return "an empty value is not a count";
                    if (value.find('-') != std::string::npos) return "'" + value + "' is negative; expected a count >= 0";
                    return "";
                },
                ""));
        } else if (starts_with(type, "INT")) {
            option->check(CLI::Validator(
                [](std::string& value) -> std::string { return value.empty() ? "an empty value is not an integer" : ""; }, ""));
        } else if (starts_with(type, "FLOAT") || (starts_with(type, "TEXT") && !path)) {
            option->check(CLI::Validator(
                [](std::string& value) -> std::string {
                    std::size_t start = 0;
                    while (start <= value.size()) {
                        const std::size_t end = std::min(value.find(',', start), value.size());
                        if (non_finite_number(value.substr(start, end - start)))
                            return "'" + value + "' holds a non-finite number; expected finite values";
                        start = end + 1;
                    }
                    return "";
                },
                ""));
        }
    }
    for (CLI::App* command : app.get_subcommands([](CLI::App*) { return true; })) add_number_checks(*command);
}

}  // namespace

void refuse_malformed_numbers(CLI::App& app) { add_number_checks(app); }

std::string one_line(const std::string& text) {
    std::string line;
    for (std::size_t i = 0; i < text.size(); ++i) {
        if (text[i] == '\r') continue;
        if (text[i] == '\n') {
            if (i + 1 < text.size()) line += "; ";
        } else {
            line += text[i];
        }
    }
    return line;
}

void refuse_output_over_input(const std::string& output, const std::vector<std::string>& inputs) {
    namespace fs = std::filesystem;
    // What a writer may replace: the output and, for a detached NRRD header, its data file.
    std::vector<fs::path> written{fs::path(output)};
    if (output.size() > 5 && output.compare(output.size() - 5, 5, ".nhdr") == 0)
        written.push_back(fs::path(output).replace_extension(".raw"));
    for (const std::string& spec : inputs) {
        fs::path input(spec);
        std::error_code ec;
        if (!fs::exists(input, ec)) {
            // FILE.h5:/dataset reads FILE.h5.
            const auto colon = spec.find(':');
            if (colon == std::string::npos || !fs::exists(spec.substr(0, colon), ec)) continue;
            input = spec.substr(0, colon);
        }
        for (const fs::path& out : written) {
            const bool same = fs::exists(out, ec) ? fs::equivalent(out, input, ec)
                                                  : fs::weakly_canonical(out, ec) == fs::weakly_canonical(input, ec);
            if (same)
                throw InvalidArgument("output " + out.string() + " is the input " + spec +
                                      " (or a link to it): choose another output name");
        }
    }
}

TemporaryDirectory::TemporaryDirectory(const std::string& prefix)
    : path_(std::filesystem::temp_directory_path() / (prefix + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path_);
}

TemporaryDirectory::~TemporaryDirectory() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
}

nlohmann::json json_number(double value) {
    if (std::isfinite(value)) return value;
    return value > 0 ? "inf" : (value < 0 ? "-inf" : "nan");
}

std::pair<std::size_t, std::size_t> parse_image_size(const std::string& text, const std::string& what) {
    std::size_t w = 0, h = 0;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%zux%zu%c", &w, &h, &tail) != 2 || w < 1 || h < 1 || w > 16384 || h > 16384)
        throw InvalidArgument(what + " '" + text + "': expected WIDTHxHEIGHT, each in [1, 16384]");
    return {w, h};
}

std::size_t parse_bytes(const std::string& text, const std::string& what) {
    double v = 0;
    char unit[8] = {0};
    const int n = std::sscanf(text.c_str(), "%lf%7s", &v, unit);
    const std::string u = n == 2 ? unit : "";
    double scale = 0;
    for (const auto& [name, factor] : std::initializer_list<std::pair<const char*, double>>{
             {"", 1}, {"B", 1}, {"KiB", 1024.0}, {"MiB", 1024.0 * 1024}, {"GiB", 1024.0 * 1024 * 1024}, {"KB", 1e3}, {"MB", 1e6}, {"GB", 1e9}})
        if (u == name) scale = factor;
    if (n < 1 || scale == 0 || !(v > 0)) throw InvalidArgument(what + " '" + text + "': expected a size like 512MiB or 2GiB");
    return static_cast<std::size_t>(v * scale);
}

namespace {
Communicator* launch_group = nullptr;
}

Communicator* launch_communicator() { return launch_group; }
void set_launch_communicator(Communicator* comm) { launch_group = comm; }

}  // namespace tamr::cli
