// State: exactly what a checkpoint holds. Anything that affects the future of a run lives
// here; everything else (Workspace) is rebuilt from Model + State, bit for bit.
//
// The list of fields is written once, in for_each_state_field() below: the digest, the
// checkpoint writer and the reader all iterate it, so nothing can be saved but not hashed.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

namespace lsm {

// Friction memory of one touching unbonded pair, keyed by the stable pair identity
// (i << 32 | j, i < j), never by a memory address.
enum class PairState : std::uint8_t {
    dynamic = 0,
    static_ = 1,
    stopping = 2,
    starting = 3,
    bouncing = 4
};

struct FrictionPairs {
    std::vector<std::uint64_t> key;   // sorted ascending
    std::vector<std::uint8_t> state;  // PairState of the last solve
    std::vector<double> accel;        // last friction acceleration f (warm start), model units
    std::vector<double> shear;        // accumulated shear force (Eq. 32, cundall), model units
};

// Energy ledger (docs/MODEL.md, "Energy ledger") and running observables. Sign convention: W_* is
// the work done ON the system by the plates (energy added); E_v, E_h and E_f are energy removed
// from the mechanical budget. Balance: E_ke + E_p + E_f + E_v + E_h - W_ext = E0.
struct Ledger {
    double E0 = 0.0;       // total mechanical energy of the initial state
    double E_f = 0.0;      // fracture energy (Eq. 70)
    double E_v = 0.0;      // work done against viscosity (Eqs. 71-73)
    double E_h = 0.0;      // heat: work done against intrinsic friction (Eqs. 75-77)
    double E_h_neg = 0.0;  // summed negative heat increments (Eq. 94)
    double E_th =
        0.0;  // theoretical heat mu * N * 2V integrated (docs/MODEL.md, "Observables", Eq. 96)
    double W_H = 0.0;                // horizontal plate work (Eq. 79)
    double W_top = 0.0;              // normal-load work on the top plate (Eq. 80, W+)
    double W_bottom = 0.0;           // normal-load work on the bottom plate (Eq. 80, W-)
    double max_abs_W = 0.0;          // max |W_ext| so far
    double max_abs_imbalance = 0.0;  // max |E_ke + E_p + E_f + E_v + E_h - W_ext - E0| so far
    double mu_f_weight = 0.0;        // time over which mu_f was accumulated
    double mu_f_sum = 0.0;           // time-weighted sum of mu_f
    double mu_f_sq_sum = 0.0;        // time-weighted sum of mu_f^2
    double mu_f_min = std::numeric_limits<double>::infinity();
    double mu_f_max = -std::numeric_limits<double>::infinity();
    std::int64_t bonds_broken = 0;
    double fault_slip = 0.0;  // mean x-displacement of the upper block's fault face minus the
                              // lower block's (Model::upper_face, lower_face), r0

    double W_ext() const { return W_H + W_top + W_bottom; }
    // docs/MODEL.md, "Energy ledger": max over the run of |imbalance| / max(|E0|, max |W_ext|), the
    // scale taken over the whole run (so the first steps, when W_ext is still ~0, are not divided
    // by ~0).
    double max_energy_error() const {
        const double scale = std::max(std::abs(E0), max_abs_W);
        return scale > 0.0 ? max_abs_imbalance / scale : max_abs_imbalance;
    }
};

// Friction solver diagnostics over the run (docs/MODEL.md, "Friction", "diagnostics are data").
// Part of State so that a resumed run reports exactly what an uninterrupted one does.
struct FrictionCounters {
    static constexpr int kComponentBins = 12;  // component sizes 1, 2-3, 4-7, ..., >= 2048
    std::int64_t solves = 0;                   // half steps in which the friction solver ran
    std::int64_t pair_solves = 0;              // sum over solves of the number of pairs
    std::int64_t newton_iterations = 0;        // lsm: active-set Newton iterations, all solves
    std::int64_t newton_max = 0;               // lsm: most Newton iterations in one solve
    std::int64_t state_iterations = 0;         // lsm: outer state (bouncing) loop iterations
    std::int64_t iterations = 0;               // iterative: Jacobi sweeps, all solves
    std::int64_t oscillations = 0;             // iterative: static<->dynamic flips inside a solve
    std::int64_t primal_rescues = 0;         // lsm: solves finished by the primal active-set method
    std::int64_t pgs_rescues = 0;            // lsm: solves finished by the projected Gauss-Seidel
    std::int64_t unconverged = 0;            // solves that hit the paper's fallback (Sec. "lsm")
    std::int64_t factorizations = 0;         // lsm: LDL' factorizations (ordering kept
                                             //   while the pair pattern holds)
    std::int64_t klu_factorizations = 0;     // lsm: LU fallbacks (KLU) where D was not safely > 0
    std::int64_t factor_updates = 0;         // lsm: LDL' factors updated row by row instead
    std::int64_t largest_system = 0;         // most pairs in one solve
    std::int64_t static_pairs = 0;           // pair-solves that ended static or stopping
    std::int64_t sliding_pairs = 0;          // ... dynamic or starting
    std::int64_t bouncing_pairs = 0;         // ... bouncing (slip reversed inside the half step)
    std::int64_t cundall_dt_violations = 0;  // half steps above the Eq. 38 bound
    double max_slip_residual = 0.0;          // max |w_end| of static/stopping pairs
    double max_kkt_residual = 0.0;           // max natural residual |f - clip(f - w/G_pp)|
    // lsm: the Newton systems factored by the connected components of their free pairs.
    std::int64_t component_factorizations_dense = 0;   // components of <= 48 pairs factored
    std::int64_t component_factorizations_sparse = 0;  // larger ones (sparse LDL', own AMD)
    std::int64_t components_reused = 0;  // unchanged components whose factor was kept (same G)
    std::int64_t largest_component = 0;  // most pairs in one factored component
    std::int64_t component_sizes[kComponentBins] = {};  // factored components by size, log2 bins
};

// Time-step record and the memory of the adaptive rule (Eqs. 98-100).
struct DtRecord {
    static constexpr int kBins = 12;  // time-weighted histogram, log bins from 0.01 to 1
    double next = 0.0;                // the step the next step() takes
    double gamma_memory = 0.0;        // Delta t_gamma of the last step (Eq. 99); 0: none yet
    double vmax_prev = 0.0;           // |v|max at the end of the last step (Eq. 100)
    double min = 0.0, max = 0.0;
    double max_precision_factor = 0.0;  // max of |v|max dt / r0 (Eq. 67)
    std::int64_t redone = 0;            // steps redone (paper: with half the step)
    double histogram[kBins] = {};       // model time spent at dt in each bin
    double quiet_time = 0.0;            // predictive rule: model time since the last step in which
                              // |v|max > K or a touching pair slid (0 under the paper's rule)
};

struct State {
    std::int64_t step = 0;
    double time = 0.0;  // t of positions and velocities

    std::vector<double> x, z;               // positions at t (x wrapped into [0, length_x))
    std::vector<double> vx, vz;             // velocities at t (after the first half kick into t)
    std::vector<std::uint8_t> bond_broken;  // per Model::bonds entry; irreversible
    std::vector<double> heat;               // friction heat per particle (half of each pair's)
    FrictionPairs pairs;
    FrictionCounters friction;
    DtRecord dt;
    Ledger ledger;
    // The top plate's x displacement since t = 0, not wrapped (the sum of the drift's dt v_x),
    // r0: with a machine spring, its extension is the load point's displacement minus this
    // (docs/MODEL.md, "Machine stiffness"); x alone, wrapped into [0, length_x), cannot tell.
    double top_plate_shift = 0.0;
};

// Bump when a field is added, removed or changes meaning (checkpoint format version).
inline constexpr int kStateLayoutVersion = 9;  // 9: State::top_plate_shift
static_assert(sizeof(Ledger) == 18 * 8, "Ledger changed: bump kStateLayoutVersion");
static_assert(sizeof(FrictionCounters) == (24 + FrictionCounters::kComponentBins) * 8,
              "FrictionCounters changed: bump kStateLayoutVersion");
static_assert(sizeof(DtRecord) == (8 + DtRecord::kBins) * 8,
              "DtRecord changed: bump kStateLayoutVersion");

// Every State field, once, in a fixed order. The visitor has
//   template <class T> void scalar(std::string_view name, T& value);        // trivially copyable
//   template <class T> void array(std::string_view name, std::vector<T>& values);
// The digest, the checkpoint writer and the reader all use this list, so nothing can be
// saved but not hashed, or hashed but not saved.
template <class V>
void for_each_state_field(State& s, V&& v) {
    v.scalar("step", s.step);
    v.scalar("time", s.time);
    v.array("x", s.x);
    v.array("z", s.z);
    v.array("vx", s.vx);
    v.array("vz", s.vz);
    v.array("bond_broken", s.bond_broken);
    v.array("heat", s.heat);
    v.array("pairs_key", s.pairs.key);
    v.array("pairs_state", s.pairs.state);
    v.array("pairs_accel", s.pairs.accel);
    v.array("pairs_shear", s.pairs.shear);
    v.scalar("friction_counters", s.friction);
    v.scalar("dt_record", s.dt);
    v.scalar("ledger", s.ledger);
    v.scalar("top_plate_shift", s.top_plate_shift);
}

}  // namespace lsm
