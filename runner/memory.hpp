// The memory a run needs, estimated before anything is built, against what this process may use.
#pragma once

#include "scenario.hpp"

namespace lsm::io {

// Throws ScenarioError (exit 2) naming the estimate and the limit that refuses it.
void check_memory(const LoadedScenario& scenario);

}  // namespace lsm::io
