#pragma once
// Progress and diagnostic messages. Everything goes to stderr so that stdout stays clean for
// machine-readable output (the CLI prints JSON there).

#include <string_view>

namespace tamr {

enum class LogLevel { quiet = 0, info = 1, debug = 2 };

/// Messages above this level are dropped. Default: info. Thread safe.
void set_log_level(LogLevel level);
LogLevel log_level();

/// Writes one line "tamr: <message>" to stderr if `level` is enabled. Thread safe.
void log_message(LogLevel level, std::string_view message);

inline void log_info(std::string_view message) { log_message(LogLevel::info, message); }
inline void log_debug(std::string_view message) { log_message(LogLevel::debug, message); }

}  // namespace tamr
