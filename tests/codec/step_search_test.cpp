#include "tamr/codec/step_search.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "tamr/core/error.hpp"

namespace tamr {
namespace {

// A synthetic codec: rmse = c step^a, bits = d step^-b (monotone, as real builds are about).
struct PowerModel {
    double c, a, d, b;
    StepTrial at(double step) const { return {step, c * std::pow(step, a), d * std::pow(step, -b)}; }
};

// Runs the search as tamr compress does; returns the trials' count.
std::size_t run(StepSearch& search, const std::function<StepTrial(double)>& codec) {
    while (true) {
        const double step = search.next_step();
        EXPECT_TRUE(std::isfinite(step) && step > 0) << step;
        if (search.record(codec(step)) || search.exhausted()) break;
    }
    return search.trials().size();
}

std::string describe(const PowerModel& m, const RateTarget& t) {
    return t.to_string() + " on rmse = " + std::to_string(m.c) + " step^" + std::to_string(m.a) + ", bits = " + std::to_string(m.d) +
           " step^-" + std::to_string(m.b);
}

const PowerModel kModels[] = {
    {0.3, 1.0, 2.0, 0.5}, {0.1, 1.5, 0.5, 1.0}, {1.0, 0.5, 4.0, 0.3}, {0.29, 1.0, 1.0, 2.0}, {3.0, 2.0, 0.05, 0.8}, {0.05, 0.8, 8.0, 0.6},
};

TEST(StepSearch, PsnrRmseAndSizeTargetsAreMetWithinEightTrials) {
    const double range = 255;
    for (const PowerModel& m : kModels) {
        // Targets the model reaches at steps from about 0.01 to 100.
        std::vector<RateTarget> targets;
        for (double step : {0.05, 1.0, 20.0}) {
            const StepTrial t = m.at(step);
            targets.push_back({RateTarget::Kind::psnr, std::round(20 * std::log10(range / t.rmse))});
            targets.push_back({RateTarget::Kind::rmse, t.rmse});
            targets.push_back({RateTarget::Kind::bits_per_voxel, t.bits_per_voxel});
        }
        for (const RateTarget& target : targets) {
            StepSearch search(target, range, 8);
            const std::size_t trials = run(search, [&](double s) { return m.at(s); });
            EXPECT_LE(trials, 8u);
            const auto best = search.best();
            ASSERT_TRUE(best.has_value()) << describe(m, target);
            EXPECT_TRUE(search.meets(search.trials()[*best])) << describe(m, target) << " after " << trials << " trials";
            // The search stops at the first trial that meets the target, and best() is it.
            if (search.meets(search.trials().back())) EXPECT_EQ(*best, trials - 1) << describe(m, target);
        }
    }
}

// Trials on a sample of the slabs (docs/decisions.md, "Trials on a sample of the slabs"): the
// sample's files are biased against the whole volume's (measured 0.3-1.2 dB and up to 17% of
// the bits on a stack of CTs), modelled here as rmse and bits scaled. With them as the prior,
// the first own trial is where the sample's secant puts the aim, and the second moves by the
// sample's slope: on a power model (the same exponents) that meets every target in two trials.
TEST(StepSearch, ASamplesTrialsAsThePriorMeetEveryTargetInTwoOwnTrials) {
    const double range = 255;
    std::size_t with = 0, without = 0;
    for (const PowerModel& m : kModels) {
        const PowerModel sample{1.15 * m.c, m.a, 1.2 * m.d, m.b};
        for (double at : {0.05, 1.0, 20.0}) {
            const StepTrial t = m.at(at);
            for (const RateTarget& target : {RateTarget{RateTarget::Kind::psnr, std::round(20 * std::log10(range / t.rmse))},
                                             RateTarget{RateTarget::Kind::rmse, t.rmse},
                                             RateTarget{RateTarget::Kind::bits_per_voxel, t.bits_per_voxel}}) {
                StepSearch pre(target, range, 8);
                run(pre, [&](double s) { return sample.at(s); });
                ASSERT_GE(pre.trials().size(), 2u) << describe(m, target);  // the sample's first trial is a guess
                StepSearch search(target, range, 8);
                search.set_prior(pre.trials());
                // Before an own trial: where the sample's power law reaches the aim (PSNR + 0.4
                // dB, RMSE / 10^(0.4/20), 0.996 B).
                const double first = search.next_step();
                const StepTrial s1 = sample.at(first);
                if (target.kind == RateTarget::Kind::psnr)
                    EXPECT_NEAR(search.psnr(s1), target.value + 0.4, 0.05) << describe(m, target);
                else if (target.kind == RateTarget::Kind::rmse)
                    EXPECT_NEAR(s1.rmse / (target.value * std::pow(10.0, -0.4 / 20)), 1, 0.01) << describe(m, target);
                else
                    EXPECT_NEAR(s1.bits_per_voxel / (0.996 * target.value), 1, 0.01) << describe(m, target);
                const std::size_t own = run(search, [&](double s) { return m.at(s); });
                EXPECT_LE(own, 2u) << describe(m, target);
                ASSERT_TRUE(search.best().has_value());
                EXPECT_TRUE(search.meets(search.trials()[*search.best()])) << describe(m, target);
                with += own;
                StepSearch alone(target, range, 8);
                without += run(alone, [&](double s) { return m.at(s); });
            }
        }
    }
    EXPECT_LT(with, without);
}

// The sample's bits at the whole volume's step come from the sample's two trials nearest it,
// interpolated in log-log (exact on a power law, also past the trials), so the ratio is the
// whole volume's bias alone; the nearer trial alone where both share its step; 1 without a
// sample; clamped to [1/2, 2].
TEST(StepSearch, SampleBitsRatioIsTheWholeVolumesBitsOverTheSamplesAtItsStep) {
    const auto sample_at = [](double step) { return StepTrial{step, 1.0, 3.0 * std::pow(step, -0.7)}; };
    const std::vector<StepTrial> sample = {sample_at(1), sample_at(100), sample_at(8), sample_at(10)};
    for (const double step : {9.0, 12.0, 7.5, 60.0}) {
        const StepTrial whole{step, 1.0, 0.85 * sample_at(step).bits_per_voxel};
        EXPECT_NEAR(sample_bits_ratio(sample, whole), 0.85, 1e-9) << step;
    }
    const StepTrial whole{9.0, 1.0, 0.5};
    EXPECT_EQ(sample_bits_ratio({}, whole), 1.0);
    EXPECT_DOUBLE_EQ(sample_bits_ratio({StepTrial{8, 1, 0.4}, StepTrial{8, 1, 0.9}}, whole), 0.5 / 0.4);
    EXPECT_EQ(sample_bits_ratio({StepTrial{9, 1, 0.1}}, whole), 2.0);
    EXPECT_EQ(sample_bits_ratio({StepTrial{9, 1, 5.0}}, whole), 0.5);
}

TEST(StepSearch, MeetsIsTheTargetsWindow) {
    StepSearch psnr({RateTarget::Kind::psnr, 40}, 100, 8);
    const double at40 = 100 * std::pow(10.0, -40.0 / 20);  // rmse of exactly 40 dB
    EXPECT_NEAR(psnr.psnr({1, at40, 1}), 40.0, 1e-9);
    EXPECT_TRUE(psnr.meets({1, at40 * 0.99, 1}));
    EXPECT_FALSE(psnr.meets({1, at40 * 1.01, 1}));           // below 40 dB
    EXPECT_FALSE(psnr.meets({1, at40 * std::pow(10.0, -1.1 / 20), 1}));  // above 41 dB: wasteful
    EXPECT_TRUE(std::isinf(psnr.psnr({1, 0, 1})));
    StepSearch rmse({RateTarget::Kind::rmse, 0.5}, 100, 8);
    EXPECT_TRUE(rmse.meets({1, 0.5, 1}));
    EXPECT_TRUE(rmse.meets({1, 0.46, 1}));
    EXPECT_FALSE(rmse.meets({1, 0.501, 1}));
    EXPECT_FALSE(rmse.meets({1, 0.44, 1}));
    StepSearch bits({RateTarget::Kind::bits_per_voxel, 2}, 100, 8);
    EXPECT_TRUE(bits.meets({1, 9, 2}));
    EXPECT_TRUE(bits.meets({1, 9, 1.985}));  // within 1% below
    EXPECT_FALSE(bits.meets({1, 9, 2.01}));
    EXPECT_FALSE(bits.meets({1, 9, 1.975}));  // 1.25% below: bits left unused
}

// within() is the window's one edge, and rmse_cap() the RMSE at that edge (the error-bounded
// family's search aims at it).
TEST(StepSearch, WithinIsTheConstraintsEdgeAndRmseCapItsRmse) {
    StepSearch psnr({RateTarget::Kind::psnr, 40}, 100, 8);
    EXPECT_NEAR(psnr.rmse_cap(), 1.0, 1e-12);
    EXPECT_TRUE(psnr.within({1, 1.0, 9}));
    EXPECT_TRUE(psnr.within({1, 0.2, 9}));  // 54 dB: within, not in the window
    EXPECT_FALSE(psnr.meets({1, 0.2, 9}));
    EXPECT_TRUE(psnr.within({1, 0, 9}));    // lossless
    EXPECT_FALSE(psnr.within({1, 1.001, 9}));
    StepSearch rmse({RateTarget::Kind::rmse, 0.5}, 100, 8);
    EXPECT_EQ(rmse.rmse_cap(), 0.5);
    EXPECT_TRUE(rmse.within({1, 0.1, 9}));
    EXPECT_FALSE(rmse.within({1, 0.51, 9}));
    StepSearch bits({RateTarget::Kind::bits_per_voxel, 2}, 100, 8);
    EXPECT_TRUE(std::isinf(bits.rmse_cap()));
    EXPECT_TRUE(bits.within({1, 9, 0.5}));
    EXPECT_FALSE(bits.within({1, 0, 2.01}));
}

TEST(StepSearch, AnUnreachableTargetGivesNoTrialOrOneWithinTheConstraint) {
    // The error never falls below 1 (a floor): a 0.5 rmse or a 60 dB target cannot be met and
    // no trial is within them.
    const auto floored = [](double s) { return StepTrial{s, std::max(1.0, 0.3 * s), 2.0 / std::sqrt(s)}; };
    for (const RateTarget& target : {RateTarget{RateTarget::Kind::rmse, 0.5}, RateTarget{RateTarget::Kind::psnr, 60}}) {
        StepSearch search(target, 255, 8);
        EXPECT_LE(run(search, floored), 8u) << target.to_string();  // or ends where it would build a step again
        EXPECT_TRUE(search.exhausted()) << target.to_string();
        EXPECT_FALSE(search.best().has_value()) << target.to_string();
    }
    // Sizes never fall below 3 bits: 1 bit/voxel is out of reach.
    const auto sized = [](double s) { return StepTrial{s, 0.3 * s, 3.0 + 1.0 / s}; };
    StepSearch small({RateTarget::Kind::bits_per_voxel, 1}, 255, 8);
    EXPECT_EQ(run(small, sized), 8u);
    EXPECT_FALSE(small.best().has_value());

    // The error jumps over the window [0.89, 1] (from 0.5 to 2 at step 1): the window cannot
    // be met, but trials below the jump are within the constraint; best() keeps the smallest
    // file among them.
    const auto jump = [](double s) { return StepTrial{s, s < 1 ? 0.5 * s : 2 * s, 1.0 / s}; };
    StepSearch search({RateTarget::Kind::rmse, 1.0}, 255, 8);
    run(search, jump);
    const auto best = search.best();
    bool any_within = false;
    for (const StepTrial& t : search.trials()) any_within |= t.rmse <= 1.0;
    ASSERT_EQ(best.has_value(), any_within);
    if (best) {
        const StepTrial& kept = search.trials()[*best];
        EXPECT_LE(kept.rmse, 1.0);
        for (const StepTrial& t : search.trials())
            if (t.rmse <= 1.0) EXPECT_LE(kept.bits_per_voxel, t.bits_per_voxel);
    }
}

TEST(StepSearch, BestPrefersAMetTrialThenTheClosestWithinTheConstraint) {
    StepSearch search({RateTarget::Kind::rmse, 1.0}, 255, 8);
    search.record({1, 0.5, 4});    // within, not met
    search.record({2, 0.7, 3});    // within, not met, smaller file
    search.record({4, 1.5, 1});    // beyond the constraint
    ASSERT_TRUE(search.best().has_value());
    EXPECT_EQ(*search.best(), 1u);
    EXPECT_TRUE(search.record({3, 0.95, 2}));
    EXPECT_EQ(*search.best(), 3u);
    StepSearch size({RateTarget::Kind::bits_per_voxel, 2}, 255, 8);
    size.record({1, 0.5, 3});   // too large
    size.record({2, 0.9, 1});   // within
    size.record({3, 1.2, 0.5});  // within, worse error
    EXPECT_EQ(*size.best(), 1u);
    StepSearch none({RateTarget::Kind::psnr, 50}, 255, 8);
    EXPECT_FALSE(none.best().has_value());
}

TEST(StepSearch, ExhaustedAfterMaxTrials) {
    StepSearch search({RateTarget::Kind::rmse, 1.0}, 255, 3);
    for (int i = 0; i < 3; ++i) {
        EXPECT_FALSE(search.exhausted());
        search.record({double(i + 1), 10, 1});
    }
    EXPECT_TRUE(search.exhausted());
}

// With a finest step the search never asks for a finer one, and a target that needs one
// exhausts it at once, before max_trials; targets reached above the floor are unaffected.
TEST(StepSearch, TheFinestStepBoundsTheSearchAndEndsItWhereTheTargetNeedsAFinerOne) {
    const PowerModel m{0.3, 1.0, 2.0, 0.5};  // rmse = 0.3 step: 0.03 needs step 0.1
    StepSearch search({RateTarget::Kind::rmse, 0.03}, 255, 8);
    search.set_min_step(1.0);
    std::size_t trials = 0;
    while (true) {
        const double step = search.next_step();
        EXPECT_GE(step, 1.0);
        ++trials;
        if (search.record(m.at(step)) || search.exhausted()) break;
    }
    EXPECT_LT(trials, 8u);
    EXPECT_EQ(search.trials().back().step, 1.0);
    EXPECT_FALSE(search.best().has_value());
    StepSearch reached({RateTarget::Kind::rmse, 3.0}, 255, 8);
    reached.set_min_step(1.0);
    run(reached, [&](double s) { return m.at(s); });
    ASSERT_TRUE(reached.best().has_value());
    EXPECT_TRUE(reached.meets(reached.trials()[*reached.best()]));
}

TEST(StepSearch, TargetsThatAreNotFiniteOrNotPositiveAreRejected) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (double v : {nan, std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()}) {
        EXPECT_THROW(StepSearch({RateTarget::Kind::psnr, v}, 255), InvalidArgument) << v;
        EXPECT_THROW(StepSearch({RateTarget::Kind::rmse, v}, 255), InvalidArgument) << v;
        EXPECT_THROW(StepSearch({RateTarget::Kind::bits_per_voxel, v}, 255), InvalidArgument) << v;
    }
    for (double v : {0.0, -1.0}) {
        EXPECT_THROW(StepSearch({RateTarget::Kind::rmse, v}, 255), InvalidArgument) << v;
        EXPECT_THROW(StepSearch({RateTarget::Kind::bits_per_voxel, v}, 255), InvalidArgument) << v;
    }
    // A PSNR may be any finite number, but needs a peak.
    EXPECT_NO_THROW(StepSearch({RateTarget::Kind::psnr, -3}, 255));
    EXPECT_NO_THROW(StepSearch({RateTarget::Kind::psnr, 0}, 255));
    EXPECT_THROW(StepSearch({RateTarget::Kind::psnr, 40}, 0), InvalidArgument);
    EXPECT_THROW(StepSearch({RateTarget::Kind::psnr, 40}, nan), InvalidArgument);
    // Error and size targets do not need a range.
    EXPECT_NO_THROW(StepSearch({RateTarget::Kind::rmse, 1}, 0));
}

// The error-bounded mode's step walk: a size with two valleys in log(step) and a hump where
// the walk starts (as the vorticity's at 3% of its range) is walked into the deeper valley on
// either side, within its budget.
TEST(BoundedStepWalk, FindsTheDeeperOfTwoValleysFromTheHumpWithinItsBudget) {
    for (const double deep : {-5.0, 5.0}) {  // log2 of the deeper valley's step, either side of the start at 1
        const auto size = [&](double step) {
            const double x = std::log2(step);
            return std::min(1.0 + 0.05 * (x - deep) * (x - deep), 1.2 + 0.05 * (x + deep) * (x + deep));
        };
        std::vector<double> built;
        const double best = walk_bounded_step(1.0, 8, [&](double step) {
            built.push_back(step);
            return size(step);
        });
        EXPECT_LE(built.size(), 8u);
        EXPECT_NEAR(std::log2(best), deep, 0.51) << deep;
        for (const double s : built) EXPECT_LE(size(best), size(s)) << "the smallest file built is the one returned";
    }
    // A plateau far above the start (the Tucker part gone, the residual alone) that beats the
    // valley near it is found, from beyond the hump between them.
    const auto plateau = [](double step) {
        const double x = std::log2(step);
        return x > 10 ? 1.0 : std::min(1.1 + 0.01 * (x - 2) * (x - 2), 1.3);
    };
    const double far = walk_bounded_step(1.0, 8, plateau);
    EXPECT_EQ(plateau(far), 1.0) << far;
    // One build of budget: the start, nothing else.
    std::size_t builds = 0;
    EXPECT_EQ(walk_bounded_step(3.0, 1, [&](double) { return ++builds; }), 3.0);
    EXPECT_EQ(builds, 1u);
}

}  // namespace
}  // namespace tamr
