// The friction hook of the stepper (docs/MODEL.md, "Friction"). Each half step the stepper hands
// the method the touching unbonded pairs and the frictionless end-of-half-step velocities; the
// method returns one signed tangential acceleration f per pair (applied +f t to i, -f t to j, Eq.
// 11) such that v_end = v_free + h * c * sum(+-f t). The methods (iterative, cundall, lsm) plug in
// here without touching the step.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "lsm/model.hpp"
#include "lsm/state.hpp"
#include "lsm/workspace.hpp"

namespace lsm {

struct HalfStep {
    double h = 0.0;                    // half-step length (Delta tau = dt/2)
    const double* vx_start = nullptr;  // v at the start of the half step, per particle
    const double* vz_start = nullptr;
    const double* vx_free = nullptr;  // v at the end without friction, per particle
    const double* vz_free = nullptr;
    const double* response = nullptr;  // c per particle: 1/(1 + h nu/M) (implicit half), 1
                                       // (explicit half), 0 (plates: infinite mass to friction)
};

struct FrictionOutput {
    std::vector<double> f;            // one acceleration per contact
    std::vector<double> tau_reverse;  // bouncing pairs: instant the slip passed 0 (in [0, h]);
                                      // NaN otherwise. Used to book the true heat (Eq. 76).
};

// Where this process's friction solves spent their time, by phase (seconds; lsm only). Like
// the wall time, a Workspace matter and not State: a resumed run counts from zero.
struct FrictionPhaseSeconds {
    double graph = 0.0;         // the pairs as a graph over their particles (rebuilt when the
                                // contacts changed), their tangents and responses
    double setup = 0.0;         // free slips, the components carried over, the warm start
    double first_newton = 0.0;  // each Newton solve's first step: every end slip, every
                                // component factored (or kept) and solved, every set
    double later_newton = 0.0;  // the steps after it, which redo only what changed
    double later_factor = 0.0;  // ... of which forming and factoring the changed components
    double bouncing = 0.0;      // the bouncing pass (Eqs. 39-48, 66)
    double states = 0.0;        // states, friction memory and residuals (Eq. 64)
    // The whole time (phases and bookkeeping) of the solves whose matrix G was the last
    // solve's, bit for bit, so that they kept its factors: the same pairs, tangents and one
    // response (PairGraph::unit_factor). That is each step's first half kick, at the instant of
    // the last step's second.
    double same_matrix = 0.0;
};

class FrictionSolver {
  public:
    virtual ~FrictionSolver() = default;
    virtual FrictionMethod method() const = 0;
    // contacts: this step's touching pairs (sorted); memory: their friction memory, aligned
    // with contacts (key, state, warm-start acceleration, shear force); counters: run totals.
    virtual void solve(const Model& m, const std::vector<Contact>& contacts, const HalfStep& hs,
                       FrictionPairs& memory, FrictionCounters& counters, FrictionOutput& out) = 0;
    // Symbolic analyses of the sparse system done by this process: a Workspace matter (a
    // resumed run analyses its first pattern anew), so not part of the State.
    virtual std::int64_t pattern_analyses() const { return 0; }
    // lsm: components whose factor a half kick kept from the one before it at the same instant
    // (this process's work, not State: a resumed run starts without them).
    virtual std::int64_t factors_kept() const { return 0; }
    // lsm: the solves' time by phase (nullptr: not measured by this method).
    virtual const FrictionPhaseSeconds* phase_seconds() const { return nullptr; }
};

// Throws std::invalid_argument for an unknown method.
std::unique_ptr<FrictionSolver> make_friction_solver(const Model& m);
std::unique_ptr<FrictionSolver> make_lsm_solver(const Model& m);

// Re-aligns the friction memory with this step's contacts: pairs still touching keep their
// state, acceleration and shear force; new pairs start "dynamic" with no memory (Sec. "lsm":
// "For particles coming into contact, the state is set to dynamic"); lost pairs are dropped.
void align_pair_memory(const std::vector<Contact>& contacts, FrictionPairs& memory,
                       FrictionPairs& scratch);

// ---- shared pieces of the methods --------------------------------------------------------

// The coupling of the pairs through shared particles: w_end = w_free + G f (docs/MODEL.md,
// "Friction"), G = h J C J^T, stored as a symmetric CSC matrix over the pairs. The pattern depends
// only on which pairs share a particle; the values on h and the particles' responses.
struct ContactCoupling {
    int n = 0;
    std::vector<int> col_begin;  // CSC column pointers (n + 1)
    std::vector<int> row;        // row indices, sorted within a column
    std::vector<int> diag;       // position of the diagonal entry of each column
    std::vector<double> value;   // G values
    // Construction scratch: per pair its two particles, entry kinds for value computation.
    std::vector<std::int32_t> entry_particle;  // the shared particle of each off-diagonal entry
    std::vector<std::uint64_t> pattern_keys;   // contact keys the pattern was built for
    std::vector<int> scratch_first, scratch_pairs_of, scratch_fill;  // pattern build scratch
};

// Rebuilds the pattern when the contact set changed; returns true if it did.
bool update_coupling_pattern(const std::vector<Contact>& contacts, ContactCoupling& g);
// Fills g.value for this half step.
void compute_coupling_values(const std::vector<Contact>& contacts, const HalfStep& hs,
                             ContactCoupling& g);
// Slip of every pair at the start and (frictionless) end of the half step.
void pair_slips(const std::vector<Contact>& contacts, const HalfStep& hs, std::vector<double>& w0,
                std::vector<double>& wfree);
// w = wfree + G f.
void end_slips(const ContactCoupling& g, const std::vector<double>& wfree,
               const std::vector<double>& f, std::vector<double>& w);

}  // namespace lsm
