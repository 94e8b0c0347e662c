// The thread tuner (runner/thread_tuner.hpp) on synthetic step times: it keeps the candidate
// whose steps were faster, follows a change of the machine at the next trial, and counts every
// step under the candidate it ran with.
#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "thread_tuner.hpp"

namespace lsm::io {
namespace {

ThreadTuningOptions small_options() {
    ThreadTuningOptions o;
    o.warmup_steps = 4;
    o.trial_steps = 3;
    o.rounds = 2;
    o.first_period_steps = 10;
    o.period_steps = 10;
    o.decisive_ratio = 0.0;  // every trial all its rounds (the early end: its own tests)
    return o;
}

// Runs `steps` steps; a step takes seconds(on_threads) of wall time.
void run(ThreadTuner& t, int steps, const std::function<double(bool)>& seconds) {
    for (int k = 0; k < steps; ++k) t.after_step(seconds(t.on_threads()));
}

TEST(ThreadTuner, KeepsOneThreadWhenItsStepsAreFaster) {
    ThreadTuner t(ParallelThresholds{}, true, small_options());
    // warm-up 4 + trial 2 rounds x 2 candidates x 3 steps = 16 steps
    run(t, 16, [](bool threads) { return threads ? 2.0 : 1.0; });
    EXPECT_EQ(t.counters().trials, 1);
    EXPECT_FALSE(t.on_threads());
    // every loop on one thread: thresholds no loop reaches
    EXPECT_EQ(t.current().items, std::numeric_limits<std::int32_t>::max());
    EXPECT_EQ(t.current().pairs, std::numeric_limits<std::int64_t>::max());
    EXPECT_EQ(t.counters().kept_one_thread, 1);
    // each candidate had rounds x trial_steps = 6 timed steps
    EXPECT_DOUBLE_EQ(t.counters().trial_seconds_threads, 12.0);
    EXPECT_DOUBLE_EQ(t.counters().trial_seconds_one_thread, 6.0);
}

TEST(ThreadTuner, KeepsTheThreadsWhenTheyAreFasterOrWithinTheMargin) {
    for (const double one_thread : {3.0, 0.98 * 2.0}) {  // slower; faster by less than 3 %
        ThreadTuner t(ParallelThresholds{}, true, small_options());
        run(t, 16, [&](bool threads) { return threads ? 2.0 : one_thread; });
        EXPECT_EQ(t.counters().trials, 1);
        EXPECT_TRUE(t.on_threads()) << one_thread;
        EXPECT_EQ(t.counters().kept_one_thread, 0);
    }
}

TEST(ThreadTuner, TrialsAlternateABBAAndEveryStepIsCounted) {
    ThreadTuner t(ParallelThresholds{}, true, small_options());
    std::string order;
    for (int k = 0; k < 16; ++k) {
        order += t.on_threads() ? 'A' : 'B';
        t.after_step(t.on_threads() ? 2.0 : 1.0);
    }
    // warm-up on the threads, then A B | B A in slices of 3 steps
    EXPECT_EQ(order,
              "AAAA"
              "AAABBB"
              "BBBAAA");
    const auto& c = t.counters();
    EXPECT_EQ(c.steps_on_threads + c.steps_on_one_thread, 16);
    EXPECT_EQ(c.steps_on_threads, 10);
}

TEST(ThreadTuner, FollowsTheMachineAtTheNextTrial) {
    ThreadTuner t(ParallelThresholds{}, true, small_options());
    run(t, 16, [](bool threads) { return threads ? 2.0 : 1.0; });
    ASSERT_FALSE(t.on_threads());
    // The machine changes: the threads now pay. Kept period (10) and the next trial (12).
    run(t, 22, [](bool threads) { return threads ? 1.0 : 2.0; });
    EXPECT_EQ(t.counters().trials, 2);
    EXPECT_TRUE(t.on_threads());
    EXPECT_EQ(t.counters().steps_on_threads + t.counters().steps_on_one_thread, 38);
}

TEST(ThreadTuner, AnUnfinishedTrialCountsItsStepsAndSeconds) {
    ThreadTuner t(ParallelThresholds{}, true, small_options());
    // warm-up 4 (not timed), then A for 3 steps and B for 3: the run ends inside the trial
    run(t, 10, [](bool threads) { return threads ? 2.0 : 1.0; });
    const auto& c = t.counters();
    EXPECT_EQ(c.trials, 0);
    EXPECT_EQ(c.steps_on_threads, 7);
    EXPECT_EQ(c.steps_on_one_thread, 3);
    EXPECT_DOUBLE_EQ(c.trial_seconds_threads, 6.0);
    EXPECT_DOUBLE_EQ(c.trial_seconds_one_thread, 3.0);
}

TEST(ThreadTuner, OptionsThatWouldNeverEndATrialAreRaised) {
    ThreadTuningOptions o = small_options();
    o.rounds = 0;
    o.trial_steps = 0;
    ThreadTuner t(ParallelThresholds{}, true, o);
    // one round of one step per candidate after the warm-up of 4
    run(t, 6, [](bool threads) { return threads ? 2.0 : 1.0; });
    EXPECT_EQ(t.counters().trials, 1);
    EXPECT_FALSE(t.on_threads());
}

TEST(ThreadTuner, KeptPeriodsDoubleFromTheFirstToTheLongest) {
    ThreadTuningOptions o = small_options();
    o.first_period_steps = 5;
    o.period_steps = 18;
    ThreadTuner t(ParallelThresholds{}, true, o);
    // Each trial is 12 steps; the kept periods after trials 1, 2, 3, 4 are 5, 10, 18, 18.
    std::vector<int> trial_ends;
    for (int k = 1; k <= 4 + 4 * 12 + 5 + 10 + 18; ++k) {
        const auto before = t.counters().trials;
        t.after_step(t.on_threads() ? 2.0 : 1.0);
        if (t.counters().trials != before) trial_ends.push_back(k);
    }
    EXPECT_EQ(trial_ends, (std::vector<int>{4 + 12, 4 + 24 + 5, 4 + 36 + 15, 4 + 48 + 33}));
}

TEST(ThreadTuner, ADecisiveFirstRoundEndsTheTrial) {
    for (const bool threads_win : {true, false}) {
        ThreadTuningOptions o = small_options();
        o.decisive_ratio = 1.3;
        ThreadTuner t(ParallelThresholds{}, true, o);
        // warm-up 4, then one round A B of 3 steps each; the loser takes 1.5x the winner
        run(t, 10, [&](bool threads) { return threads == threads_win ? 2.0 : 3.0; });
        const auto& c = t.counters();
        EXPECT_EQ(c.trials, 1) << threads_win;
        EXPECT_EQ(c.decided_early, 1);
        EXPECT_EQ(t.on_threads(), threads_win);
        EXPECT_EQ(c.steps_on_one_thread, 3);
        EXPECT_DOUBLE_EQ(c.trial_seconds_threads, threads_win ? 6.0 : 9.0);
        EXPECT_DOUBLE_EQ(c.trial_seconds_one_thread, threads_win ? 9.0 : 6.0);
    }
}

TEST(ThreadTuner, AnUndecidedFirstRoundRunsEveryRound) {
    ThreadTuningOptions o = small_options();
    o.decisive_ratio = 1.3;
    ThreadTuner t(ParallelThresholds{}, true, o);
    // one thread 1.25x the threads' time: below the ratio, so both rounds are timed
    run(t, 10, [](bool threads) { return threads ? 2.0 : 2.5; });
    EXPECT_EQ(t.counters().trials, 0);
    run(t, 6, [](bool threads) { return threads ? 2.0 : 2.5; });
    EXPECT_EQ(t.counters().trials, 1);
    EXPECT_EQ(t.counters().decided_early, 0);
    EXPECT_TRUE(t.on_threads());
    EXPECT_DOUBLE_EQ(t.counters().trial_seconds_one_thread, 15.0);
}

TEST(ThreadTuner, DisabledKeepsTheGivenThresholds) {
    const ParallelThresholds given{123, 456};
    ThreadTuner t(given, false, small_options());
    run(t, 100, [](bool threads) { return threads ? 2.0 : 1.0; });
    EXPECT_TRUE(t.on_threads());
    EXPECT_EQ(t.current().items, 123);
    EXPECT_EQ(t.current().pairs, 456);
    EXPECT_EQ(t.counters().trials, 0);
    EXPECT_EQ(t.counters().steps_on_threads, 100);
    EXPECT_FALSE(t.counters().enabled);
}

}  // namespace
}  // namespace lsm::io
