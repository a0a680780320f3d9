#pragma once
// Wall-clock timing of phases (gram, eig/svd, ttm, core) reported by the decompositions.

#include <chrono>
#include <map>
#include <string>

namespace tamr {

/// Seconds since construction or the last restart(), from a monotonic clock.
class Stopwatch {
public:
    Stopwatch() : start_(std::chrono::steady_clock::now()) {}
    void restart() { start_ = std::chrono::steady_clock::now(); }
    double seconds() const {
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    }

private:
    std::chrono::steady_clock::time_point start_;
};

/// Accumulated seconds per named phase. Not thread safe: one per algorithm run.
class PhaseTimes {
public:
    void add(const std::string& phase, double seconds) { seconds_[phase] += seconds; }
    double get(const std::string& phase) const {
        auto it = seconds_.find(phase);
        return it == seconds_.end() ? 0.0 : it->second;
    }
    const std::map<std::string, double>& all() const { return seconds_; }
    void merge(const PhaseTimes& other) {
        for (const auto& [phase, s] : other.seconds_) seconds_[phase] += s;
    }

private:
    std::map<std::string, double> seconds_;
};

/// Adds the lifetime of the scope to one phase of a PhaseTimes (which may be null).
class ScopedPhase {
public:
    ScopedPhase(PhaseTimes* times, std::string phase) : times_(times), phase_(std::move(phase)) {}
    ~ScopedPhase() {
        if (times_) times_->add(phase_, watch_.seconds());
    }
    ScopedPhase(const ScopedPhase&) = delete;
    ScopedPhase& operator=(const ScopedPhase&) = delete;

private:
    PhaseTimes* times_;
    std::string phase_;
    Stopwatch watch_;
};

}  // namespace tamr
