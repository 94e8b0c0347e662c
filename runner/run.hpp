// The run driver: builds the lattice from a loaded scenario, steps it to the requested model
// time, samples the observables on their cadence and writes the outputs after the steps.
#pragma once

#include <csignal>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "lsm/state.hpp"
#include "scenario.hpp"

namespace lsm::io {

struct RunOptions {
    std::string out_dir;  // where summary.json and timeseries.csv go
    int threads = 1;      // OpenMP threads of the step
    bool quiet = false;   // no progress output
    bool resume = false;  // continue from the newest usable checkpoint in out_dir/checkpoints
    // With threads > 1: choose while running between the thresholds set (lsm/parallel.hpp)
    // and one thread, by timing steps both ways (thread_tuner.hpp). Speed only, never a bit.
    bool tune_threads = true;
    nlohmann::json sweep_case;  // set for one case of a sweep: echoed in the summary
};

// Whether a run to model time `until` takes another step: it stops at the step boundary nearest
// `until` (model time is a sum of steps: round-off). The run loop's rule, and the Python
// module's, so that both stop at the same step.
inline bool steps_remain(const State& s, double until) {
    return s.time + 0.5 * s.dt.next < until;
}

// Set by the SIGINT/SIGTERM handler: the run finishes its step, checkpoints and throws
// Interrupted (exit code 5).
extern volatile std::sig_atomic_t g_stop_signal;

struct Interrupted : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Whether out_dir/summary.json is the summary of a completed run of the scenario whose
// resolved document hashes to scenario_sha256 (LoadedScenario::sha256).
bool completed_run_of(const std::string& out_dir, const std::string& scenario_sha256);

// Runs the scenario and returns the summary that was written to out_dir/summary.json.
// Throws lsm::NumericalFailure (exit 3) or OutputError (exit 4); on either no summary.json is
// left in out_dir.
nlohmann::json run_scenario(const LoadedScenario& scenario, const RunOptions& options);

}  // namespace lsm::io
