// The friction hook of the stepper (SPEC §3). Each half step the stepper hands the method the
// touching unbonded pairs and the frictionless end-of-half-step velocities; the method returns
// one signed tangential acceleration f per pair (applied +f t to i, -f t to j, Eq. 11) such
// that v_end = v_free + h * c * sum(+-f t). The methods (iterative, cundall, lsm) plug in here
// without touching the step.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "lsm/model.hpp"
#include "lsm/state.hpp"
#include "lsm/workspace.hpp"

namespace lsm {

struct HalfStep {
    double h = 0.0;                // half-step length (Delta tau = dt/2)
    bool first = true;             // first half (t-dt/2 -> t, viscosity implicit) or second
    const double* vx_start = nullptr;  // v at the start of the half step, per particle
    const double* vz_start = nullptr;
    const double* vx_free = nullptr;   // v at the end without friction, per particle
    const double* vz_free = nullptr;
    const double* response = nullptr;  // c per particle: 1/(1 + h nu/M) (implicit half), 1
                                       // (explicit half), 0 (plates: infinite mass to friction)
};

class FrictionSolver {
public:
    virtual ~FrictionSolver() = default;
    virtual FrictionMethod method() const = 0;
    // contacts: this step's touching pairs (sorted); memory: their friction memory, aligned
    // with contacts; f: output, one acceleration per contact.
    virtual void solve(const Model& m, const std::vector<Contact>& contacts, const HalfStep& hs,
                       FrictionPairs& memory, std::vector<double>& f) = 0;
};

// Throws std::invalid_argument for a method this build does not provide.
std::unique_ptr<FrictionSolver> make_friction_solver(FrictionMethod method);

}  // namespace lsm
