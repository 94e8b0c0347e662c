// The memory a run needs, estimated before anything is built, against what this process may use.
#pragma once

#include <string>

#include "scenario.hpp"

namespace lsm::io {

struct MemoryEstimate {
    double particles = 0.0, samples = 0.0;  // lattice size; time-series samples of the run
    double series_bytes = 0.0, need_bytes = 0.0;
    double available_bytes = 0.0;  // +infinity when nothing limits it
    std::string limited_by;        // what sets available_bytes
};
MemoryEstimate estimate_memory(const LoadedScenario& scenario);

// Throws ScenarioError (exit 2) naming the estimate and the limit that refuses it.
void check_memory(const LoadedScenario& scenario);

}  // namespace lsm::io
