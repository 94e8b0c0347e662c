// Parameter sweeps (scenario key `sweep`): expansion into cases, parallel execution of one
// lsm-runner process per case, the index file, and a Slurm job-array script.
#pragma once

#include <string>
#include <vector>

#include "lsm/parallel.hpp"
#include "scenario.hpp"

namespace lsm::io {

struct SweepCase {
    std::string name;                    // case_000, ...
    std::vector<std::string> overrides;  // "key=value", applied like --set
    nlohmann::json values;               // {key: value}
    std::string sha256;                  // of the case's resolved scenario (LoadedScenario::sha256)
};

// The cases of resolved["sweep"]; empty when the scenario has no sweep. Throws ScenarioError
// for inconsistent entries (zip lengths, an entry with neither or both of values/range, more
// than 100000 cases). `user_overrides` are the command line's --set (sc was loaded with them).
std::vector<SweepCase> expand_sweep(const LoadedScenario& sc,
                                    const std::vector<std::string>& user_overrides);

// The environment variable run_sweep() gives its case processes: its own process id. A case
// process that finds it asks the kernel for SIGTERM when that parent dies (and stops at once if
// it is already gone), so a killed sweep leaves no case running (watch_sweep_parent()).
inline constexpr const char* kSweepParentVariable = "LSM_SWEEP_PARENT";
void watch_sweep_parent();

struct SweepOptions {
    std::string scenario_path;
    std::vector<std::string> user_overrides;  // the command line's --set, passed to every case
    std::string out_dir;
    int jobs = 1;
    int threads = 1;
    // Passed to every case: the loops' thresholds and whether the case tunes them
    // (thread_tuner.hpp); speed only.
    ParallelThresholds parallel;
    bool tune_threads = true;
    bool quiet = false;
    std::vector<std::string> slurm_options;  // "name=value": #SBATCH --name=value (Slurm script)
};

// Runs every unfinished case (a case with summary.json is skipped; others resume), at most
// `jobs` at a time, and writes out_dir/sweep_index.json. Returns 0 if every case completed,
// else the exit code of the first case that failed (5 if the sweep was interrupted).
int run_sweep(const LoadedScenario& sc, const std::vector<SweepCase>& cases, const SweepOptions& o);

// Writes a Slurm job-array script running one case per array task with the same layout, or,
// for a scenario without a sweep (no cases), a job script running the scenario itself. Every
// value and path is quoted for bash; ScenarioError for an --out the #SBATCH lines cannot carry.
void write_slurm_script(const std::string& path, const LoadedScenario& sc,
                        const std::vector<SweepCase>& cases, const SweepOptions& o);

}  // namespace lsm::io
