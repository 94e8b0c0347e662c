// Force laws (small evaluators) and the elastic force pass F_I(x) (Eqs. 5-7).
#pragma once

#include <cmath>
#include <limits>

#include "lsm/lattice.hpp"
#include "lsm/parallel.hpp"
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

// A bond's separation x_i - x_j and length, with the minimum image across a periodic x of
// length L (half_L = L/2; without one L = 0 and half_L = +inf). The force pass and the break
// test compute it alike, so the break test's lengths are the pass's, bit for bit.
struct Separation {
    double dx = 0.0, dz = 0.0, r = 0.0;
};
inline Separation separation(double xi, double zi, double xj, double zj, double L, double half_L) {
    double dx = xi - xj;
    dx = dx - (dx > half_L ? L : 0.0) + (dx < -half_L ? L : 0.0);  // minimum image, as selects
    const double dz = zi - zj;
    return {dx, dz, std::sqrt(dx * dx + dz * dz)};
}
// The bond limit of a broken bond (Workspace::bond_limit).
inline constexpr double kBrokenBondLimit = -std::numeric_limits<double>::infinity();

// Fills ws.fx/fz with F_I at the current positions (bonds intact per state.bond_broken, plus
// repulsion of ws.contacts) and returns the potential energy E_p (Eq. 69).
// Each particle sums its own bonds in slot order, so the result does not depend on the
// thread count (Newton's third law holds bit for bit: dx_ji == -dx_ij in IEEE arithmetic).
double compute_elastic_forces(const Model& m, const State& s, Workspace& ws);

// Rebuilds the per-bond intact mask (and sizes the per-bond buffers) from state.bond_broken.
void refresh_bond_mask(const Model& m, const State& s, Workspace& ws);

}  // namespace lsm
