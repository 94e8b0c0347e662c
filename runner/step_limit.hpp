// The runner's check of the time step against the step limit measured on the lattice
// (lsm/stability.hpp), made once at the start of a fresh run.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "lsm/model.hpp"
#include "lsm/state.hpp"
#include "scenario.hpp"

namespace lsm::io {

struct StepLimitCheck {
    double limit_initial = 0.0;  // 2/omega_max of the State as built
    double limit_loaded = 0.0;   // ... with the normal load's uniaxial strain applied
    double limit = 0.0;          // the smaller one: what the step is checked against
    std::vector<std::string> warnings;
};

// Measures the limits (the lattice: bonds, contacts, plates; not cundall's springs, see
// lsm/stability.hpp) and checks the step the run will use (fixed: time.dt; adaptive:
// time.dt and time.adaptive.dt_max). A step at or above the limit throws the ScenarioError of
// its key (exit 2) unless time.allow_unstable_dt is set (then it is a warning); a step within
// time.step_limit_margin of it is a warning. Also checks the normal load: a force Eq. 92 cannot
// give (not finite, not positive) or one that would compress the lattice by its whole height
// throws the ScenarioError of its key; a uniaxial strain above 10 % is a warning.
StepLimitCheck check_step_limit(const LoadedScenario& scenario, const Model& m, const State& s);

// Steps between two measurements during a run: one costs a few hundred force evaluations
// without friction (flat fault: 200 Lanczos steps), about 1 % of this many steps.
inline constexpr std::int64_t kStepLimitCheckSteps = 10000;

// The same measurement on the State as it is now (loaded, sheared), made every
// kStepLimitCheckSteps steps (by the step count, so an interrupted and resumed run measures at
// the same steps). Returns a warning, or "" if the step keeps time.step_limit_margin below the
// limit or the same kind of warning (within the margin, above the limit) is already in
// `warnings`: each kind is given once per run.
std::string check_step_limit_now(const ScenarioValues& v, const Model& m, const State& s,
                                 const std::vector<std::string>& warnings);

// A numerical failure's message, followed by the step-limit warnings of the run if there are
// any (a run stopped by a blow-up writes no summary, and --quiet prints no warning).
std::string with_step_limit_warnings(const std::string& failure,
                                     const std::vector<std::string>& warnings);

}  // namespace lsm::io
