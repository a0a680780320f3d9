#include "tamr/core/progress.hpp"

#include <unistd.h>

#include <cstdio>

#include "tamr/core/log.hpp"

namespace tamr {

namespace {

std::string amount(double value, const std::string& unit) {
    char buffer[64];
    if (unit == "bytes") {
        if (value >= 1e9)
            std::snprintf(buffer, sizeof buffer, "%.2f GB", value / 1e9);
        else
            std::snprintf(buffer, sizeof buffer, "%.1f MB", value / 1e6);
    } else {
        std::snprintf(buffer, sizeof buffer, "%.0f %s", value, unit.c_str());
    }
    return buffer;
}

}  // namespace

Progress::Progress(std::string label, std::uint64_t total, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total),
      enabled_(log_level() != LogLevel::quiet) {}

Progress::~Progress() { finish(); }

void Progress::advance(std::uint64_t amount) {
    std::lock_guard lock(mutex_);
    done_ += amount;
    const double now = watch_.seconds();
    // A terminal line redraws twice a second; a log file gets a line every 10 s.
    const double interval = isatty(fileno(stderr)) ? 0.5 : 10.0;
    if (now >= 0.5 && now - last_draw_ >= interval) {
        last_draw_ = now;
        draw(false);
    }
}

void Progress::finish() {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    finished_ = true;
    // A line for work that took long enough to have shown progress.
    if (last_draw_ >= 0 || watch_.seconds() > 1.0) draw(true);
}

void Progress::draw(bool final) {
    if (!enabled_) return;
    const double seconds = std::max(1e-9, watch_.seconds());
    const double rate = static_cast<double>(done_) / seconds;
    const double fraction = total_ ? static_cast<double>(done_) / static_cast<double>(total_) : 1.0;
    const double eta = rate > 0 && total_ > done_ ? static_cast<double>(total_ - done_) / rate : 0.0;
    const bool tty = isatty(fileno(stderr));
    std::fprintf(stderr, "%stamr: %s: %3.0f%% %s of %s, %s/s, %s %.0f s%s", tty ? "\r" : "", label_.c_str(),
                 100.0 * fraction, amount(double(done_), unit_).c_str(), amount(double(total_), unit_).c_str(),
                 amount(rate, unit_).c_str(), final ? "took" : "ETA", final ? seconds : eta,
                 tty && !final ? "   " : "\n");
    std::fflush(stderr);
}

}  // namespace tamr
