// Workspace: scratch rebuilt from Model + State at any time (never checkpointed). Its buffers
// are sized once, so the step allocates nothing in steady state.
#pragma once

#include <cstdint>
#include <vector>

namespace lsm {

// A touching unbonded pair at x(t) (r < r0), i < j. The frame is fixed for the whole step:
// e_r points from j to i, the tangent is t = perp(e_r) = (-e_z, e_x) (docs/MODEL.md, "Units and
// interactions"), and slip is w = (v_i - v_j) . t; a friction acceleration f is applied as +f t to
// i and -f t to j.
struct Contact {
    std::int32_t i = 0;
    std::int32_t j = 0;
    double r = 0.0;
    double ex = 0.0, ez = 0.0;  // e_r = (x_i - x_j) / r, minimum image
    double tx = 0.0, tz = 0.0;  // t = perp(e_r) = (-ez, ex)
    double a_dyn = 0.0;         // dynamic friction acceleration a_d = mu k/M (r0 - r)/r0 (Eq. 10)
};

struct Workspace {
    // Elastic forces F_I at x(t) (Eq. 5): bonds + unbonded repulsion, per particle.
    std::vector<double> fx, fz;
    // Velocities at the start of the current half step (for the ledger's mid-point rule).
    std::vector<double> vx_start, vz_start;
    // Per-bond results of the force pass at x(t): force on the bond's first particle, length
    // (reused by the break test, Eq. 2), energy; bond_on is 1 for intact bonds, 0 for broken.
    std::vector<double> bond_fx, bond_fz, bond_r, bond_e, bond_on;
    // The break test's threshold per bond: r_break while the bond is intact and breakable,
    // +inf otherwise, so the force pass can tell in passing whether any bond may break.
    std::vector<double> bond_rbreak;
    std::int64_t bonds_over_rbreak = 0;  // bonds with !(r <= bond_rbreak) in the last pass

    // Per-particle bond slots padded to a fixed degree, slot-major (slot d of particle p at
    // d * n + p): the per-particle sums run across particles in SIMD lanes, each lane adding
    // its slots in the Model's slot order. Padding points at a zero entry past the last bond
    // (bond_fx[nb] = 0), and adding +0 leaves a sum unchanged (a sum started at +0 is never -0).
    int slot_degree = 0;
    std::int32_t slot_layout_n = -1;      // particles the layout was built for
    std::vector<std::int32_t> slot_bond;  // bond index per padded slot
    std::vector<double> slot_sign;        // +1: p is the bond's first particle, -1 otherwise

    // Particles that can touch unbonded: open fault faces and particles that lost a bond.
    std::vector<std::int32_t> surface;
    bool surface_dirty = true;

    // Verlet candidate list over surface particles (superset of the contacts; cutoff r0 + skin).
    std::vector<std::uint64_t> candidates;  // pair keys i << 32 | j, sorted
    std::vector<double> ref_x, ref_z;       // surface positions when the list was built
    double skin = 0.3;
    bool candidates_valid = false;
    std::int64_t candidate_builds = 0;
    // Wall-clock seconds spent in the friction solver (reporting only, like the run's wall
    // time: never enters the State or the results).
    double friction_seconds = 0.0;
    // Cell binning scratch for building the list.
    std::vector<std::int32_t> cell_of, cell_start, cell_items;

    std::vector<Contact> contacts;  // sorted by (i, j)

    // Friction of the current half step: response c per particle.
    std::vector<double>
        response;                // of the implicit half kick (damp on free particles, 0 on plates)
    double response_damp = 0.0;  // the damp `response` holds (NaN: not written yet)
    // Per-particle scratch values for deterministic reductions (energies).
    std::vector<double> scratch;
    std::vector<double> v2_free;  // |v|^2 of free particles, 0 elsewhere (the |v|max of Eq. 98)
    std::vector<double> is_free;  // 1.0 where Model::kind is free, 0.0 on the plates

    // Block partial sums for deterministic reductions.
    std::vector<double> partial;
};

}  // namespace lsm
