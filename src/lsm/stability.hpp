// The step limit of the actual lattice: the highest angular frequency omega_max of the system
// linearised about a State, and the velocity-Verlet bound dt < 2 / omega_max.
//
// docs/MODEL.md, "Units and interactions" states omega_max = sqrt(6) (k = M = 1) for the unstrained
// infinite lattice. A loaded lattice differs: a bond of the law of Eq. 6 (force -k (r - r0) along
// e_r) has the stiffness
//   H = k e e' + k (1 - r0/r) (I - e e'),
// k along the bond and the tension -k (r - r0) / r across it, and compression and shear turn
// the bonds, so the top frequency moves with the strain (docs/VALIDATION.md, "step limit").
//
// What is linearised (the forces the step evaluates, Table V):
//   - intact bonds (Eq. 6) and touching unbonded pairs (repulsion, r < r0 (1 + 1e-9): pairs at
//     r0 to round-off touch as soon as they vibrate), both with H above;
//   - cundall friction (unless options.cundall_springs is off): the shear spring K_s (Eq. 33)
//     along the tangent of every touching pair, as if none slid (sliding pairs add nothing: the
//     upper side). The spring's force is capped at the dynamic value, so past its own bound
//     (Eq. 38) it saturates rather than diverges: the runner checks the lattice without it and
//     leaves the springs to Eq. 38 (friction.cundall.enforce_dt_bound);
//   - the rigid plates as the stepper moves them: no horizontal freedom (prescribed speed),
//     one vertical freedom per plate (independent load, Eq. 82) or one for both (symmetric,
//     Eq. 81), the plate's mass being its particles'.
// Not linearised, and why the bound is not lowered by leaving them out:
//   - static friction (iterative, lsm) is a constraint (zero slip), not a stiffness: a
//     constrained system's top frequency is at most the free one's (Rayleigh quotient on a
//     subspace);
//   - viscosity (Eq. 9) as the step applies it (explicit in one half kick, implicit in the
//     other) damps the modes below the limit and leaves the limit at omega dt / 2 = 1 (the
//     amplification matrix of one mode: spectral radius 1 up to there, for nu 0 and 0.064);
//   - the position dependence of the dynamic friction a_d (Eq. 10), mu k / r0 per sliding pair,
//     is not a stiffness (not symmetric); its effect is inside the margin the runner keeps,
//     which was measured on runs that slide (docs/RELIABILITY.md).
//
// Method: Lanczos iteration on A = P M^-1 K (P: the plates' constraints; A is symmetric, the
// mass being the same for every particle) from a fixed pseudo-random start vector, with the
// three-term recurrence only (no reorthogonalisation: the largest Ritz value still converges
// to the largest eigenvalue; lost orthogonality only repeats converged values). Ritz values lie
// inside the spectrum, so omega_max is approached from below; the iteration stops when the
// largest Ritz value changed by less than `tolerance` (relative) over `check_every` steps.
// Deterministic: fixed start vector, fixed order of every sum, same bits for any thread count.
// Reads the Model and State only (no Workspace of a Simulation is touched).
#pragma once

#include <cstdint>

#include "lsm/model.hpp"
#include "lsm/state.hpp"

namespace lsm {

struct StabilityOptions {
    int max_iterations = 600;     // Lanczos steps at most
    int check_every = 25;         // steps between convergence checks
    double tolerance = 1e-7;      // relative change of omega_max^2 between two checks
    std::uint64_t seed = 0x5eed;  // start vector's pseudo-random stream
    bool cundall_springs = true;  // cundall: linearise the shear springs K_s (see above)
};

struct StabilityEstimate {
    double omega_max = 0.0;     // largest angular frequency, 1 / model time
    double dt_limit = 0.0;      // 2 / omega_max: velocity Verlet is unstable above it
    int iterations = 0;         // Lanczos steps taken
    double change = 0.0;        // relative change of omega_max^2 over the last check_every steps
    std::int64_t bonds = 0;     // intact bonds linearised
    std::int64_t contacts = 0;  // touching unbonded pairs linearised
};

StabilityEstimate estimate_stability(const Model& m, const State& s,
                                     const StabilityOptions& opt = {});

// The State with every particle moved by the homogeneous strain (x, z) -> (x + exx x + exz z,
// z + ezz z) about the lattice's lowest row, x wrapped into [0, length_x). Plates move with
// the lattice. A periodic lattice keeps its period, so exx must be 0 there (throws
// std::invalid_argument otherwise). For tests and for a loaded reference state.
State strained_state(const Model& m, const State& s, double exx, double ezz, double exz);

}  // namespace lsm
