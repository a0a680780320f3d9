#include "tamr/core/log.hpp"

#include <atomic>
#include <cstdio>
#include <mutex>

namespace tamr {

namespace {
std::atomic<LogLevel> g_level{LogLevel::info};
std::mutex g_mutex;
}  // namespace

void set_log_level(LogLevel level) { g_level.store(level); }
LogLevel log_level() { return g_level.load(); }

void log_message(LogLevel level, std::string_view message) {
    if (static_cast<int>(level) > static_cast<int>(g_level.load())) return;
    std::lock_guard lock(g_mutex);
    std::fprintf(stderr, "tamr: %.*s\n", static_cast<int>(message.size()), message.data());
    std::fflush(stderr);
}

}  // namespace tamr
