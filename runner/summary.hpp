// The run's summary (schemas/summary.schema.json): what was built, how the step went, the
// energy ledger, heat and friction, the event catalogue, bonds and the State digest.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>

#include "checkpoint.hpp"
#include "grains.hpp"
#include "lsm/stepper.hpp"
#include "scenario.hpp"
#include "thread_tuner.hpp"

namespace lsm::io {

// What this invocation did (a resumed run's earlier pieces are not in it).
struct Invocation {
    double wall_seconds = 0.0;
    std::int64_t steps = 0;
    int threads = 1;
    double grain_seconds = 0.0;          // wall time of the grains' bookkeeping (GrainRecorder)
    ThreadTuningCounters thread_tuning;  // what the tuner chose (thread_tuner.hpp)
};

// `progress` holds the series up to the final time (its last sample at the final State);
// `grains`: the model's grains as bodies (the grains section, for a model with a gouge).
nlohmann::json make_summary(const LoadedScenario& scenario, const Simulation& sim,
                            const RunProgress& progress, const Invocation& invocation,
                            const GrainBodies& grains);

}  // namespace lsm::io
