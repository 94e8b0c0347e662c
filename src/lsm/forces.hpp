// Force laws (small evaluators) and the elastic force pass F_I(x) (Eqs. 5-7).
#pragma once

#include "lsm/lattice.hpp"
#include "lsm/workspace.hpp"

namespace lsm {

// Eq. 6 for an intact bond at separation r: the force on n along e_r = (x_n - x_m)/r is
// -k (r - r0); energy 1/2 k (r - r0)^2 (Eq. 1 without the constant V0).
struct BondLaw {
    double k = 1.0;
    double r0 = 1.0;
    double force_along_er(double r) const { return -k * (r - r0); }
    double energy(double r) const { return 0.5 * k * (r - r0) * (r - r0); }
};

// Unbonded pair (Eq. 6 with R = r0): repulsion only while r < r0, nothing otherwise.
struct RepulsionLaw {
    double k = 1.0;
    double r0 = 1.0;
    double force_along_er(double r) const { return r < r0 ? -k * (r - r0) : 0.0; }
    double energy(double r) const { return r < r0 ? 0.5 * k * (r - r0) * (r - r0) : 0.0; }
};

// Loops over fewer items than this run on one thread. At the flat fault's 4,096 particles a
// loop takes one to a few microseconds, about what an OpenMP fork-join costs on a quiet
// machine, and far less than it costs when the other core is busy (a region then waits for a
// descheduled thread). Results are the same bits either way.
inline constexpr std::int32_t kParallelMinItems = 32768;

// body(i) for i in [0, n) as one SIMD loop, across the threads when n is large enough. Below
// the threshold no OpenMP region is entered at all (an `if` clause would still call into the
// runtime for a team of one). body must not depend on the order of the iterations.
template <class Body>
inline void parallel_simd_for(std::int32_t n, Body&& body) {
    if (n >= kParallelMinItems) {
#pragma omp parallel for simd schedule(static)
        for (std::int32_t i = 0; i < n; ++i) body(i);
    } else {
        // A copy the parallel branch never sees: that branch takes the body's address, after
        // which g++ 12 must assume the loop's stores may change what the body captured, reloads
        // it every iteration and leaves the loop scalar (measured: the viscous-work loop, ~10 %
        // of a flat-fault step).
        auto local = body;
#pragma omp simd
        for (std::int32_t i = 0; i < n; ++i) local(i);
    }
}

// Fills ws.fx/fz with F_I at the current positions (bonds intact per state.bond_broken, plus
// repulsion of ws.contacts) and returns the potential energy E_p (Eq. 69).
// Each particle sums its own bonds in slot order, so the result does not depend on the
// thread count (Newton's third law holds bit for bit: dx_ji == -dx_ij in IEEE arithmetic).
double compute_elastic_forces(const Model& m, const State& s, Workspace& ws);

// Rebuilds the per-bond intact mask (and sizes the per-bond buffers) from state.bond_broken.
void refresh_bond_mask(const Model& m, const State& s, Workspace& ws);

// Sum of f(p) over p in [0, n) in fixed blocks: the same bits for any thread count.
double deterministic_sum(Workspace& ws, std::int32_t n, const double* values);

}  // namespace lsm
