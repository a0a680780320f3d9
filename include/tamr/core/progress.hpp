#pragma once
// A progress line on stderr for long work: done/total, rate, ETA; at most a few updates per
// second, silent when the log level is quiet. Thread safe.

#include <cstdint>
#include <mutex>
#include <string>

#include "tamr/core/timer.hpp"

namespace tamr {

class Progress {
public:
    /// `unit` names what is counted: "bytes" prints MB and MB/s, anything else plain counts.
    Progress(std::string label, std::uint64_t total, std::string unit = "bytes");
    ~Progress();
    Progress(const Progress&) = delete;
    Progress& operator=(const Progress&) = delete;

    /// Adds `amount` done; redraws when enough time has passed.
    void advance(std::uint64_t amount);
    /// Prints the final line (also done by the destructor).
    void finish();

private:
    void draw(bool final);
    std::mutex mutex_;
    std::string label_;
    std::string unit_;
    std::uint64_t total_;
    std::uint64_t done_ = 0;
    Stopwatch watch_;
    double last_draw_ = -1;
    bool finished_ = false;
    bool enabled_;
};

}  // namespace tamr
