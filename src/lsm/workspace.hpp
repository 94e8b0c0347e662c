// Workspace: scratch rebuilt from Model + State at any time (never checkpointed). Its buffers
// are sized once, so the step allocates nothing in steady state.
#pragma once

#include <cstdint>
#include <vector>

#include "lsm/balanced_split.hpp"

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
    // Per-bond results of the force pass at x(t), in the lattice order of bond_pos (forces.cpp):
    // the force on the bond's first particle. Bond b's entries are at bond_pos[b].
    std::vector<double> bond_fx, bond_fz;
    // Per run of bond_runs (below): its bonds' energy, summed in fixed lanes by the pass.
    std::vector<double> bond_run_energy;
    // What the pass needs of each bond's state, in one array: its r_break while intact and
    // breakable (so that the pass can tell in passing whether any bond may break, Eq. 2), +inf
    // while intact and unbreakable, -inf once broken (no force, no energy). The pass streams
    // about 50 bytes a bond, so each per-bond array it need not read or write is worth ~15 %
    // of it: one array instead of a mask and a threshold, and neither the lengths (the break
    // test, when the pass's count calls it, computes them again, bit for bit) nor the energies
    // (summed by run as the pass goes) are stored.
    std::vector<double> bond_limit;
    std::int64_t bonds_over_rbreak = 0;  // intact bonds with !(r <= bond_limit) in the last pass

    // The lattice order of the per-bond arrays (built once per Model): bonds sorted by the
    // stripe of their first particle (kBondStripes equal ranges of particle numbers), then by
    // their rank among that particle's bonds, then by that particle, so that a row of the
    // lattice is a run of bonds whose two particles are both consecutive. The force pass reads
    // x[i], x[j] of a run as contiguous loads, not gathers; only the order in memory changes,
    // not any bond's value.
    // The stripes keep the threads' data apart: a thread's stretch of bond positions covers
    // about the particles its stretch of the force gather, the kicks and the drift covers, so
    // that it reads and writes its own cache lines. Sorted by rank over the whole lattice, each
    // thread's bonds spanned every particle, and every line the drift stored was one the other
    // core had read (1.7x slower on 2 threads; docs/PERFORMANCE.md, "Thirteenth round"). A
    // constant, so that the layout, and E_p's order, do not depend on the thread count.
    static constexpr int kBondStripes = 64;
    struct BondRun {
        std::int32_t pos = 0;  // first position in the per-bond arrays
        std::int32_t i = 0;    // first particle of the first bond (then i + 1, i + 2, ...)
        std::int32_t j = 0;    // second particle of the first bond (then j + 1, ...)
        std::int32_t len = 0;
    };
    std::int32_t bond_layout_n = -1;     // particles the layout was built for
    std::vector<std::int32_t> bond_pos;  // position of bond b in the per-bond arrays
    std::vector<BondRun> bond_runs;      // cover positions 0 ... nb - 1 in order
    // Per-particle sums in runs of consecutive particles p ... p + len - 1 with the same
    // degree whose d-th slots (Model slot order) are consecutive positions with one sign:
    // particle p + t adds sign[d] * bond_fx[pos[d] + t] over d, in slot order, so the sums
    // are those of the Model's slots, bit for bit, read with contiguous loads.
    struct SlotRun {
        std::int32_t p = 0;
        std::int32_t len = 0;
        std::int32_t degree = 0;
        std::int32_t first = 0;  // index of slot 0 in slot_run_pos / slot_run_sign
    };
    std::vector<SlotRun> slot_runs;          // cover particles 0 ... n - 1 in order
    std::vector<std::int32_t> slot_run_pos;  // per run and slot: position of its first bond
    std::vector<double> slot_run_sign;       // +1: p is the bond's first particle, -1 otherwise
    // How the bond pass (over bond positions) and the force gather (over particles) split
    // between the threads: by each thread's measured speed (balanced_split.hpp; no result
    // depends on it).
    BalancedSplit bond_split, gather_split;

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

    std::vector<Contact> contacts;              // sorted by (i, j)
    std::vector<std::int64_t> contact_offsets;  // update_contacts(): per thread, on the threads

    // Friction of the current half step: response c per particle.
    std::vector<double>
        response;                // of the implicit half kick (damp on free particles, 0 on plates)
    double response_damp = 0.0;  // the damp `response` holds (NaN: not written yet)
    // Per-particle scratch values for deterministic reductions (energies).
    std::vector<double> scratch;
    std::vector<double> is_free;  // 1.0 where Model::kind is free, 0.0 on the plates

    // Block partial sums for deterministic reductions.
    std::vector<double> partial;
    // The viscous work's block sums of the half kick under way (deterministic_sum_of's blocks),
    // summed by the kick's own loop; the blocks friction changes afterwards are summed again.
    std::vector<double> viscous_partial;
    std::vector<std::uint8_t> viscous_stale;  // per block: friction moved one of its particles
    std::vector<double> partial_max;          // ... and block maxima (deterministic_sum_and_max_of)
};

}  // namespace lsm
