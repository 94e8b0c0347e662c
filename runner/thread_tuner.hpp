// Whether the step's loops run on the threads or on one, chosen while the run goes, by timing
// steps both ways.
//
// Why: on a shared or virtual machine what a fork-join costs changes from one minute to the
// next. The 128 x 128 gouge on 2 threads ran 1.34x slower than on one in one quarter of an
// hour and 1.19x faster in the next, on the same binary (docs/PERFORMANCE.md, "Sixth round:
// threads chosen while running"). A fixed threshold is right in one of the two. The thresholds
// change no result (lsm/parallel.hpp: the same bits for any value), so the choice is a matter of
// speed alone and may follow what is measured; the State never sees it, and a resumed run equals an
// uninterrupted one whatever was chosen in either.
//
// How: a trial is `rounds` rounds of `trial_steps` steps under each candidate, in the order
// A B, then B A (drift in the machine's speed or in the physics weighs on both alike); the
// candidate with the smaller total wall time of its steps (by a margin, for one thread) is
// kept for 500 steps after the first trial, 1,000 after the second, 2,000, then 3,000 after
// each; then the next trial starts. A trial whose first round is decisive (one candidate's
// slice took `decisive_ratio` times the other's or more) ends there: the loser's steps are what
// a trial costs, and a clear winner needs no more of them. Candidates: the thresholds given
// (the loops on the threads above them) and every loop on one thread.
#pragma once

#include <cstdint>

#include "lsm/parallel.hpp"

namespace lsm::io {

struct ThreadTuningOptions {
    // The first steps of the invocation (caches, first analyses, a gouge's contacts forming)
    // are not timed.
    std::int64_t warmup_steps = 32;
    std::int64_t trial_steps = 32;  // steps per candidate and round
    std::int64_t rounds = 4;        // A B, B A, A B, B A
    // Steps under the kept candidate after the first trial, doubled after each one up to
    // period_steps: an early trial (a short run's only one) that judged wrongly, or a machine
    // that changed, is corrected soon, and a long run tries rarely.
    std::int64_t first_period_steps = 500;
    std::int64_t period_steps = 3000;
    // One thread is kept only if its steps took less than this fraction of the threads' (the
    // thresholds given are what was asked for; a trial's figures are ~256 steps of a noisy
    // machine).
    double one_thread_below = 0.97;
    // A first round in which one candidate's steps took at least this multiple of the other's
    // ends the trial (the 256 x 256 flat fault's one thread takes ~1.5x the threads' time, a
    // quiet machine's gouge threads ~1.3x one thread's; 32-step slices of a busy machine spread
    // by up to ~25 %, so a smaller ratio could be noise). 0: every trial runs all its rounds.
    double decisive_ratio = 1.3;
};

// What the tuner did in this invocation (summary.json, process.thread_tuning).
struct ThreadTuningCounters {
    bool enabled = false;
    std::int64_t trials = 0;  // trials completed
    // Steps under the given thresholds (every step when the tuner is off, with one thread
    // too: then no loop forks whatever the thresholds) and with every loop on one thread.
    std::int64_t steps_on_threads = 0;
    std::int64_t steps_on_one_thread = 0;
    std::int64_t kept_one_thread = 0;  // trials after which one thread was kept
    std::int64_t decided_early = 0;    // trials ended after their first round (decisive_ratio)
    // Wall time of the trials' steps under each candidate, an unfinished last trial included.
    double trial_seconds_threads = 0.0;
    double trial_seconds_one_thread = 0.0;
};

class ThreadTuner {
  public:
    // `threads`: the given thresholds (candidate A). Disabled: always A.
    ThreadTuner(const ParallelThresholds& threads, bool enabled, ThreadTuningOptions options = {});

    // The thresholds for the next step.
    const ParallelThresholds& current() const { return on_threads_ ? threads_ : one_thread_; }
    bool on_threads() const { return on_threads_; }
    // After a step taken under current() that took `seconds` of wall time.
    void after_step(double seconds);

    const ThreadTuningCounters& counters() const { return counters_; }

  private:
    enum class Phase { warmup, trial, kept };
    void start_trial();
    void end_trial();
    bool decisive() const;  // after the first round: one candidate clearly faster

    ParallelThresholds threads_;
    ParallelThresholds one_thread_;
    ThreadTuningOptions options_;
    ThreadTuningCounters counters_;
    Phase phase_ = Phase::kept;
    bool on_threads_ = true;
    std::int64_t steps_left_ = 0;     // in the current warm-up, slice of a trial, or kept period
    std::int64_t slice_ = 0;          // slices of the current trial done (2 per round)
    double seconds_[2] = {0.0, 0.0};  // this trial: [0] on the threads, [1] on one thread
};

}  // namespace lsm::io
