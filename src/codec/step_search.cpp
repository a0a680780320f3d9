#include "tamr/codec/step_search.hpp"

#include <algorithm>
#include <cmath>

#include "tamr/core/error.hpp"

namespace tamr {

std::string RateTarget::to_string() const {
    char text[64];
    switch (kind) {
        case Kind::psnr: std::snprintf(text, sizeof text, "psnr %g dB", value); break;
        case Kind::rmse: std::snprintf(text, sizeof text, "rmse %g", value); break;
        case Kind::bits_per_voxel: std::snprintf(text, sizeof text, "%g bits/voxel", value); break;
    }
    return text;
}

StepSearch::StepSearch(RateTarget target, double value_range, std::size_t max_trials)
    : target_(target), range_(value_range), max_trials_(std::max<std::size_t>(1, max_trials)) {
    if (!std::isfinite(target.value) || (target.kind != RateTarget::Kind::psnr && !(target.value > 0)))
        throw InvalidArgument("target " + target.to_string() + ": need a finite value" +
                              (target.kind == RateTarget::Kind::psnr ? "" : " above 0"));
    if (target.kind == RateTarget::Kind::psnr && !(value_range > 0))
        throw InvalidArgument("a PSNR target needs a volume whose values are not all equal");
}

double StepSearch::psnr(const StepTrial& t) const {
    return t.rmse > 0 ? 20 * std::log10(range_ / t.rmse) : INFINITY;
}

// Errors in log rmse, sizes in log bits: both about linear in log step.
double StepSearch::metric(const StepTrial& t) const {
    if (target_.kind == RateTarget::Kind::bits_per_voxel) return std::log(std::max(t.bits_per_voxel, 1e-12));
    return std::log(std::max(t.rmse, 1e-30));
}

double StepSearch::aim() const {
    switch (target_.kind) {
        case RateTarget::Kind::psnr: return std::log(range_ * std::pow(10.0, -(target_.value + 0.4) / 20));
        case RateTarget::Kind::rmse: return std::log(target_.value * std::pow(10.0, -0.4 / 20));
        case RateTarget::Kind::bits_per_voxel: break;
    }
    return std::log(0.996 * target_.value);
}

bool StepSearch::meets(const StepTrial& t) const {
    switch (target_.kind) {
        case RateTarget::Kind::psnr: return psnr(t) >= target_.value && psnr(t) <= target_.value + 1;
        case RateTarget::Kind::rmse: return t.rmse <= target_.value && t.rmse >= target_.value * std::pow(10.0, -1.0 / 20);
        case RateTarget::Kind::bits_per_voxel: break;
    }
    return t.bits_per_voxel <= target_.value && t.bits_per_voxel >= 0.99 * target_.value;
}

bool StepSearch::within(const StepTrial& t) const {
    switch (target_.kind) {
        case RateTarget::Kind::psnr: return psnr(t) >= target_.value;
        case RateTarget::Kind::rmse: return t.rmse <= target_.value;
        case RateTarget::Kind::bits_per_voxel: break;
    }
    return t.bits_per_voxel <= target_.value;
}

double StepSearch::rmse_cap() const {
    switch (target_.kind) {
        case RateTarget::Kind::psnr: return range_ * std::pow(10.0, -target_.value / 20);
        case RateTarget::Kind::rmse: return target_.value;
        case RateTarget::Kind::bits_per_voxel: break;
    }
    return INFINITY;
}

double StepSearch::next_step() const {
    const double goal = aim();
    const double sign = target_.kind == RateTarget::Kind::bits_per_voxel ? -1 : 1;
    const double typical = sign * (target_.kind == RateTarget::Kind::bits_per_voxel ? 0.7 : 1.0);
    // The sample's own bracket is left out: its step nearest the aim may be the bracket's edge.
    if (trials_.empty() && !prior_.empty()) return std::max(step_after(prior_, typical, false), min_step_);
    if (trials_.empty()) {
        // Uniform quantization of every coefficient: RMSE about step / sqrt(12) where codes are
        // dense, less where most fall to zero; sizes start from a guess of 48 dB at 1 bit/voxel.
        double rmse = std::exp(goal);
        if (target_.kind == RateTarget::Kind::bits_per_voxel)
            rmse = range_ * std::pow(10.0, -(48 + 8 * std::log2(target_.value)) / 20);
        return std::max(std::max(rmse, 1e-30) * 2.5, min_step_);
    }
    // One trial of its own: the sample's slope near the aim, where it has two trials.
    double slope = typical;
    if (trials_.size() == 1) {
        const double s = secant_slope(nearest(prior_));
        if (!std::isnan(s)) slope = s;
    }
    return std::max(step_after(trials_, slope, true), min_step_);
}

std::vector<StepTrial> StepSearch::nearest(std::vector<StepTrial> trials) const {
    const double goal = aim();
    std::sort(trials.begin(), trials.end(),
              [&](const StepTrial& a, const StepTrial& b) { return std::fabs(metric(a) - goal) < std::fabs(metric(b) - goal); });
    return trials;
}

double StepSearch::secant_slope(const std::vector<StepTrial>& near) const {
    if (near.size() < 2 || near[0].step == near[1].step) return NAN;
    const double sign = target_.kind == RateTarget::Kind::bits_per_voxel ? -1 : 1;
    const double s = (metric(near[0]) - metric(near[1])) / (std::log(near[0].step) - std::log(near[1].step));
    return std::isfinite(s) && sign * s > 0.1 ? sign * std::min(std::fabs(s), 4.0) : NAN;
}

double StepSearch::step_after(const std::vector<StepTrial>& trials, double slope, bool bracket) const {
    const double goal = aim();
    // The bracket: the largest step that falls short of the aim and the smallest beyond it.
    // Errors grow with the step, sizes shrink.
    const double sign = target_.kind == RateTarget::Kind::bits_per_voxel ? -1 : 1;
    double below = 0, above = INFINITY;  // steps whose metric is below / above the aim (in error terms)
    for (const StepTrial& t : trials) {
        if (sign * (metric(t) - goal) < 0) below = std::max(below, t.step);
        else above = std::min(above, t.step);
    }
    // The secant through the two trials nearest the aim; one trial: `slope`.
    const std::vector<StepTrial> near = nearest(trials);
    if (const double s = secant_slope(near); !std::isnan(s)) slope = s;
    double log_step = std::log(near[0].step) + (goal - metric(near[0])) / slope;
    // At most a factor 8 per trial, and inside the bracket (else its geometric middle).
    log_step = std::clamp(log_step, std::log(near[0].step) - std::log(8.0), std::log(near[0].step) + std::log(8.0));
    if (bracket && below > 0 && above < INFINITY) {
        const double lo = std::log(below), hi = std::log(above);
        if (!(log_step > lo && log_step < hi)) log_step = 0.5 * (lo + hi);
    }
    return std::max(std::exp(log_step), min_step_);
}

bool StepSearch::exhausted() const {
    if (trials_.size() >= max_trials_) return true;
    if (trials_.empty()) return false;
    const double next = next_step();
    return std::any_of(trials_.begin(), trials_.end(), [&](const StepTrial& t) { return t.step == next; });
}

bool StepSearch::record(const StepTrial& trial) {
    trials_.push_back(trial);
    return meets(trial);
}

std::optional<std::size_t> StepSearch::best() const {
    std::optional<std::size_t> best;
    for (std::size_t i = 0; i < trials_.size(); ++i) {
        const StepTrial& t = trials_[i];
        if (!within(t)) continue;
        if (meets(t)) return i;
        // Within the constraint, the best is the one closest to it: the smallest file for an
        // error target, the best error for a size target.
        if (!best) best = i;
        else if (target_.kind == RateTarget::Kind::bits_per_voxel ? t.rmse < trials_[*best].rmse
                                                                  : t.bits_per_voxel < trials_[*best].bits_per_voxel)
            best = i;
    }
    return best;
}

double sample_bits_ratio(std::vector<StepTrial> sample, const StepTrial& whole) {
    if (sample.empty() || !(whole.bits_per_voxel > 0) || !(whole.step > 0)) return 1;
    const auto distance = [&](const StepTrial& t) { return std::abs(std::log(t.step / whole.step)); };
    std::stable_sort(sample.begin(), sample.end(), [&](const StepTrial& a, const StepTrial& b) { return distance(a) < distance(b); });
    const StepTrial &a = sample[0], *b = sample.size() > 1 ? &sample[1] : nullptr;
    double bits = a.bits_per_voxel;
    if (b && b->step != a.step && a.bits_per_voxel > 0 && b->bits_per_voxel > 0) {
        const double t = std::log(whole.step / a.step) / std::log(b->step / a.step);
        bits = std::exp(std::log(a.bits_per_voxel) + t * (std::log(b->bits_per_voxel) - std::log(a.bits_per_voxel)));
    }
    if (!(bits > 0) || !std::isfinite(bits)) return 1;
    return std::clamp(whole.bits_per_voxel / bits, 0.5, 2.0);
}

}  // namespace tamr
