#include "thread_tuner.hpp"

#include <algorithm>
#include <limits>

namespace lsm::io {

ThreadTuner::ThreadTuner(const ParallelThresholds& threads, bool enabled,
                         ThreadTuningOptions options)
    : threads_(threads), options_(options) {
    // At least one step per slice and one round: a trial always ends.
    options_.warmup_steps = std::max<std::int64_t>(options_.warmup_steps, 0);
    options_.trial_steps = std::max<std::int64_t>(options_.trial_steps, 1);
    options_.rounds = std::max<std::int64_t>(options_.rounds, 1);
    options_.period_steps = std::max<std::int64_t>(options_.period_steps, 1);
    options_.first_period_steps =
        std::clamp<std::int64_t>(options_.first_period_steps, 1, options_.period_steps);
    one_thread_.items = std::numeric_limits<std::int32_t>::max();
    one_thread_.pairs = std::numeric_limits<std::int64_t>::max();
    counters_.enabled = enabled;
    if (!enabled) return;
    phase_ = Phase::warmup;
    steps_left_ = options_.warmup_steps;
    if (steps_left_ <= 0) start_trial();
}

void ThreadTuner::start_trial() {
    phase_ = Phase::trial;
    slice_ = 0;
    seconds_[0] = seconds_[1] = 0.0;
    on_threads_ = true;  // round 1: A B
    steps_left_ = options_.trial_steps;
}

void ThreadTuner::end_trial() {
    ++counters_.trials;
    on_threads_ = !(seconds_[1] < options_.one_thread_below * seconds_[0]);
    if (!on_threads_) ++counters_.kept_one_thread;
    phase_ = Phase::kept;
    // first_period_steps doubled (trials - 1) times, at most period_steps
    std::int64_t period = options_.first_period_steps;
    for (std::int64_t t = 1; t < counters_.trials && period < options_.period_steps; ++t)
        period *= 2;
    steps_left_ = std::min(period, options_.period_steps);
}

bool ThreadTuner::decisive() const {
    const double r = options_.decisive_ratio;
    return r > 0.0 && (seconds_[0] >= r * seconds_[1] || seconds_[1] >= r * seconds_[0]);
}

void ThreadTuner::after_step(double seconds) {
    if (on_threads_)
        ++counters_.steps_on_threads;
    else
        ++counters_.steps_on_one_thread;
    if (!counters_.enabled) return;
    if (phase_ == Phase::trial) {
        seconds_[on_threads_ ? 0 : 1] += seconds;
        (on_threads_ ? counters_.trial_seconds_threads : counters_.trial_seconds_one_thread) +=
            seconds;
    }
    if (--steps_left_ > 0) return;
    switch (phase_) {
        case Phase::warmup:
        case Phase::kept:
            start_trial();
            return;
        case Phase::trial: {
            ++slice_;
            if (slice_ == 2 * options_.rounds || (slice_ == 2 && decisive())) {
                if (slice_ < 2 * options_.rounds) ++counters_.decided_early;
                end_trial();
                return;
            }
            // Slices A B | B A | A B | ...: the candidate changes within a round and stays
            // across the boundary between rounds.
            if (slice_ % 2 == 1) on_threads_ = !on_threads_;
            steps_left_ = options_.trial_steps;
            return;
        }
    }
}

}  // namespace lsm::io
