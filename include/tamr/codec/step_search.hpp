#pragma once
// Finding the one core step (StepQuantization) that meets a user's target: a PSNR, an RMSE or
// a file size in bits per voxel. Each trial is a whole build measured exactly (the builder
// reports level 0's error as extraction writes it); the search fits log(metric) against
// log(step) through the trials nearest the target (secant), inside a bracket once it has one.
// docs/decisions.md, "Targets".

#include <cmath>
#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace tamr {

struct RateTarget {
    enum class Kind { psnr, rmse, bits_per_voxel };
    Kind kind = Kind::psnr;
    double value = 0;  ///< dB, the volume's units, or bits per voxel (8 · file bytes / voxels)

    /// "psnr 45 dB", "rmse 0.5", "1 bits/voxel".
    std::string to_string() const;
};

struct StepTrial {
    double step = 0;
    double rmse = 0;             ///< level 0 against the source
    double bits_per_voxel = 0;  ///< the whole file
    double max_error = NAN;     ///< the error-bounded mode's bound (CompressOptions::max_error); NaN for a plain build
    /// Mixed bounds: each level-0 brick at max_error or one less by this slope (the builders'
    /// finer_lambda); NaN for one bound everywhere.
    double finer_lambda = NAN;
};

class StepSearch {
public:
    /// `value_range` is max - min of the source (the PSNR's peak). Throws InvalidArgument for a
    /// target that is not finite and positive (a PSNR may be any finite number).
    StepSearch(RateTarget target, double value_range, std::size_t max_trials = 8);

    /// The finest step the search may build (0: none): below it a coefficient's code would
    /// pass the coder's limit (kMaxCoefficientCode). next_step() never goes below it.
    void set_min_step(double step) { min_step_ = step; }
    double min_step() const { return min_step_; }
    /// Trials of the same target on a sample of the volume (docs/decisions.md, "Trials on a
    /// sample of the slabs"): before the search's own first trial its step is where they put
    /// the aim, and while it has one trial of its own it moves by their slope near the aim.
    void set_prior(std::vector<StepTrial> trials) { prior_ = std::move(trials); }
    /// The step to build next.
    double next_step() const;
    /// Adds a finished trial; true when it meets the target (stop there).
    bool record(const StepTrial& trial);
    /// True when no more trials are allowed, or when the next step is one already built (the
    /// search needs a finer step than min_step(): the target is out of its reach).
    bool exhausted() const;
    /// The trial to keep: one that meets the target, else the best one within its constraint
    /// (PSNR >= P, RMSE <= E, bits <= B); none when no trial is within it.
    std::optional<std::size_t> best() const;
    const std::vector<StepTrial>& trials() const { return trials_; }
    /// PSNR of a trial in dB (20 log10(range / rmse)).
    double psnr(const StepTrial& t) const;
    /// True when the trial meets the target's window: PSNR in [P, P + 1], RMSE in
    /// [E · 10^(-1/20), E], bits in [0.99 B, B].
    bool meets(const StepTrial& t) const;
    /// True when the trial is on the allowed side of the constraint: PSNR >= P, RMSE <= E,
    /// bits <= B (the window's one edge).
    bool within(const StepTrial& t) const;
    /// The largest level-0 RMSE within the constraint: E, range · 10^(-P/20); infinite for a
    /// bits/voxel target.
    double rmse_cap() const;

private:
    double metric(const StepTrial& t) const;  // log of what the target constrains
    double aim() const;                       // log of the value aimed at, inside the window
    // `trials` sorted by the distance of their metric from the aim, nearest first.
    std::vector<StepTrial> nearest(std::vector<StepTrial> trials) const;
    // d metric / d log step through the first two of `near` (nearest() sorted: those nearest the
    // aim; kept within 0.1 and 4 in size, of the metric's sign); NaN where they give none.
    double secant_slope(const std::vector<StepTrial>& near) const;
    // The step after `trials` (not empty) by the secant nearest the aim, `slope` where they
    // give none; with `bracket` inside their bracket of the aim once they have one.
    double step_after(const std::vector<StepTrial>& trials, double slope, bool bracket) const;
    RateTarget target_;
    double range_;
    std::size_t max_trials_;
    double min_step_ = 0;
    std::vector<StepTrial> trials_, prior_;
};

/// How a sample's file sizes run against the whole volume's (docs/decisions.md, "Trials on a
/// sample of the slabs"): `whole`'s bits per voxel over the sample's at its step, the sample's
/// there interpolated in log(bits) against log(step) through its two trials nearest that step
/// (the nearer one alone where both share a step), clamped to [1/2, 2]; 1 without sample trials.
double sample_bits_ratio(std::vector<StepTrial> sample, const StepTrial& whole);

/// The error-bounded mode's Tucker step: a fine step codes noise into the core, a coarse one
/// leaves structure to the residual, and the file's size against log(step) can have two valleys
/// with a hump between them (the vorticity at a bound of 3% of its range: the Tucker part
/// carrying the volume at 5e-5, the residual alone from 3e-3, 0.56 bits/voxel at 4e-4 between),
/// and a plateau where the step is so coarse that the Tucker part is nothing (the LIDC lossless:
/// 1.073 bits/voxel from step 8192 on, 1.190 at the valley near 90, 1.27 at 512 between). So
/// from `start` it brackets by factors of 4 both ways, walks on by 4 toward the better side,
/// probes the plateau at 4096 · start (walking back down by 4 from there when it is better),
/// then tries 2 and 1/2 beside the best, then the geometric midpoints, as far as the budget
/// goes; `trial(step)` builds and returns the file's size (bytes or bits). At most `budget`
/// builds, none at a step built before; returns the step of the smallest file
/// (docs/decisions.md, "Residuals for a point-wise error bound").
template <class Trial>
double walk_bounded_step(double start, std::size_t budget, Trial&& trial) {
    using Size = decltype(trial(start));
    std::vector<std::pair<double, Size>> built;
    double best = start;
    Size smallest{};
    const auto attempt = [&](double step) {
        for (const auto& [at, size] : built)
            if (at == step) return false;  // its size is known, and was not below the best then
        if (built.size() >= budget) return false;
        const Size size = trial(step);
        built.emplace_back(step, size);
        if (built.size() > 1 && size >= smallest) return false;
        smallest = size, best = step;
        return true;
    };
    const auto walk = [&](double factor) {
        while (attempt(best * factor)) {
        }
    };
    attempt(start);
    const bool up = attempt(start * 4), down = attempt(start / 4);
    if (up || down) walk(best > start ? 4.0 : 0.25);
    if (attempt(start * 4096)) walk(0.25);
    const double centre = best;
    for (const double factor : {2.0, 0.5}) attempt(centre * factor);
    const double refined = best;
    for (const double factor : {std::sqrt(2.0), std::sqrt(0.5)}) attempt(refined * factor);
    return best;
}

}  // namespace tamr
