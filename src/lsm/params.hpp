// Scenario parameters as the core library sees them: plain values with units and the paper
// equation each comes from (Place & Mora 1999), and nothing the core does not read. No file
// format appears here: the runner fills this struct from a validated YAML scenario
// (runner/scenario.cpp); tests fill it in code. What only the runner reads (the run's name and
// length, its outputs and checkpoints, the start checks' policies) is in runner/scenario.hpp's
// RunSettings.
//
// Units: model units r0 = 1 (lattice spacing), k = 1 (bond stiffness), M = 1 (particle mass),
// hence time unit sqrt(M/k). The only non-model inputs are sigma_n (MPa), rho (kg/m^3) and
// Vp (km/s), converted by Eq. 92 into the model normal force per edge particle.
//
// Every default below must equal the default in schemas/scenario.schema.json; the test
// ScenarioSchema.DefaultsMatchParams keeps the two in agreement.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace lsm {

enum class FrictionMethod { none, iterative, cundall, lsm };
enum class LoadMode { independent, symmetric };
enum class DtPolicy { fixed, adaptive };
// Which adaptive rule: the paper's (Eqs. 98-100, halve and redo) or the predictive one
// (stepper.cpp, Simulation::predictive_dt).
enum class DtRule { paper, predictive };

// r_break value meaning "never breaks": no break test is ever made for such a bond (Eq. 2).
inline constexpr double kUnbreakable = std::numeric_limits<double>::infinity();

// The fault's profile (docs/MODEL.md, "Grains, gouge and rough faults", Fig. 1): flat (a row
// boundary) when amplitude = 0, else a seeded random profile: white noise smoothed by a Gaussian of
// the correlation length, periodic along x, mean removed, scaled so that its largest |height| is
// the amplitude.
struct FaultParams {
    double amplitude = 0.0;           // peak height of the profile about its mean line, r0
    double correlation_length = 8.0;  // width of the Gaussian smoothing kernel, r0
};

// A gouge layer of grains between the blocks (docs/MODEL.md, "Grains, gouge and rough faults";
// paper, "Grains and particles", Figs. 13-16). Grains are triangles (3 particles), diamonds (4),
// hexagons (7) and elongated hexagons (10) of lattice sites. The weights are the relative numbers
// of grains drawn of each shape; the default 1/size makes the number of grains inversely
// proportional to grain size (the paper's set-up), so that each shape covers about the same area.
struct GougeParams {
    int rows = 0;         // rows of the gouge layer between the blocks (0: no gouge)
    double jitter = 0.0;  // each grain shifted rigidly by a uniform random offset in
                          // [-jitter, jitter]^2, r0: breaks the lattice order of the layer
    double weight_triangle = 1.0 / 3.0;
    double weight_diamond = 1.0 / 4.0;
    double weight_hexagon = 1.0 / 7.0;
    double weight_elongated_hexagon = 1.0 / 10.0;
};

struct GeometryParams {
    int nx = 64;            // particles per row; the periodic length along x is nx * r0
    int block_rows = 32;    // rows of each of the two blocks (lower block first), incl. plate row
    std::int64_t seed = 1;  // seed of every random stream of the geometry (profile, tiling)
    FaultParams fault;
    GougeParams gouge;
};

// r_break value meaning "no bond at all": the pair starts as an unbonded pair (between grains
// or between gouge and blocks only; grains "not bonded mutually" in the paper's set-up).
inline constexpr double kUnbonded = 0.0;

// r_break classes (Eq. 2), in units of r0. Each bond carries the class of what it joins.
struct BreakClasses {
    double block = 1.1;            // bonds inside a block (incl. bonds to the plate rows)
    double grain = 1.5;            // bonds inside a grain of the gouge (paper: 1.5, Fig. 13)
    double between_grains = 1.04;  // bonds between two grains of the gouge (paper: 1.04)
    double gouge_block = 1.04;     // bonds between a gouge grain and a block
};

struct MaterialParams {
    double mu = 0.8;           // intrinsic friction coefficient (Eq. 10), dimensionless
    double viscosity = 0.064;  // nu of the artificial viscosity F_v = -nu v (Eq. 9), M/time
    BreakClasses r_break;
};

// One segment of a loading schedule (laboratory protocols: velocity steps, slide-hold-slide,
// normal-stress steps). A value left unset (NaN) is the previous segment's (the first
// segment's: loading.plate_speed_vp and loading.sigma_n_mpa).
inline constexpr double kInherit = std::numeric_limits<double>::quiet_NaN();
struct LoadSegment {
    double duration = 0.0;             // model time the segment lasts (sqrt(M/k))
    double plate_speed_vp = kInherit;  // V as a fraction of model Vp, either sign (negative:
                                       // reversed shear); 0 holds the plates (Fig. 6)
    double sigma_n_mpa = kInherit;     // normal stress on the plates (Eq. 92), MPa
};

struct LoadingParams {
    double sigma_n_mpa = 300.0;             // normal stress held on the plates (Eq. 92), MPa
    double rho_kg_m3 = 3000.0;              // rock density for Eq. 92, kg/m^3
    double vp_km_s = 5.196152422706632;     // rock P-wave speed for Eq. 92 (3*sqrt(3)), km/s
    double plate_speed_vp = 0.00024;        // plate speed V as a fraction of the model Vp
                                            // sqrt(9/8); top plate +V, bottom -V (Fig. 6)
    LoadMode mode = LoadMode::independent;  // Eq. 82 (independent) or Eq. 81 (symmetric)
    // The loading schedule (empty: V and sigma_n above for the whole run). Segment k spans
    // model time [T_k, T_k+1), T_0 = 0; after the last one its values hold.
    std::vector<LoadSegment> schedule;
    double schedule_ramp = 0.0;  // model time over which V and sigma_n go linearly from one
                                 // segment's values to the next's, from the boundary on
    // Machine stiffness (docs/MODEL.md, "Machine stiffness"): the top plate driven horizontally
    // through a spring from a load point moving at the plate speed V(t), instead of moving at
    // V itself. Shear stress on the plate per unit extension of the spring, MPa per r0,
    // converted like sigma_n by Eq. 92 into force per plate particle per r0; comparable with
    // the spring-slider critical stiffness k_c = sigma_n (b - a) / D_c. kRigidMachine
    // (+infinity, "rigid"): no spring, the plate moves at the prescribed V (Fig. 6).
    double machine_stiffness_mpa_per_r0 = std::numeric_limits<double>::infinity();
};

// machine_stiffness_mpa_per_r0 meaning "no spring": the top plate's x motion is prescribed.
inline constexpr double kRigidMachine = std::numeric_limits<double>::infinity();

// The loading at model time t (a pure function of t and the schedule, so nothing of it needs
// checkpointing): the plate speed V (fraction of model Vp, signed) and sigma_n (MPa).
struct LoadAt {
    double plate_speed_vp = 0.0;
    double sigma_n_mpa = 0.0;
    int segment = 0;         // index of the segment t lies in (0 without a schedule)
    double direction = 1.0;  // sign of the last non-zero speed so far (+1 before any): the
                             // sense in which mu_f, slip and events are measured
};
LoadAt load_at(const LoadingParams& l, double t);
// Displacement of the load point at model time t: the integral of V from 0 to t, exact for the
// piecewise-linear V(t) of load_at (fraction of model Vp times model time; times model_vp():
// r0). A pure function of t, like load_at.
double load_point_displacement(const LoadingParams& l, double t);
// Start time of segment k of the schedule (k = size(): its end), model time; the durations
// summed in order.
double segment_start(const LoadingParams& l, std::size_t k);
// Segment k's own values (after its ramp): V, sigma_n, k, and the sense of the drive.
LoadAt segment_load(const LoadingParams& l, std::size_t k);
// Largest |V| (fraction of model Vp) and smallest sigma_n (MPa) over the run.
double largest_speed_vp(const LoadingParams& l);
double smallest_sigma_n_mpa(const LoadingParams& l);

struct IterativeParams {
    int max_iterations = 100;  // Jacobi sweeps of Eqs. 29/31 before a solve counts as unconverged
};

struct CundallParams {
    double ks = 1.0;  // joint (shear) stiffness K_s (Eq. 33), units of k
    double c = 0.2;   // safety factor of the stability bound (Eq. 38)
};

struct LsmParams {
    int max_newton_iterations = 20;  // primal-dual active-set Newton iterations per QP solve
    int max_state_iterations = 20;   // outer loop over bouncing pairs (Table III)
    double slip_tolerance = 1e-13;   // |w_end| a static pair may keep, model velocity units
};

struct FrictionParams {
    FrictionMethod method = FrictionMethod::none;
    IterativeParams iterative;
    CundallParams cundall;
    LsmParams lsm;
};

// Adaptive time step (Eqs. 98-100), model units.
struct AdaptiveParams {
    double dt0 = 0.2;             // Delta t_0: the "normal" step (Eq. 99)
    double dt_min = 0.04;         // lower bound, used in violent events (Eq. 98)
    double dt_max = 0.5;          // used while |v|max <= K (Eq. 98)
    double K = 5e-4;              // |v|max at or below which dt = dt_max (Eq. 98), r0 per time unit
    double K_prime = 1e-3;        // scale K' of Eq. 99: dt -> dt0 K'/|v|max, r0 per time unit
    double gamma1 = 0.1;          // memory when |v|max grows (Eq. 100): adapts fast
    double gamma2 = 0.9;          // memory when |v|max falls: recovers slowly
    DtRule rule = DtRule::paper;  // paper: Eqs. 98-100 as printed; predictive: see below
    // predictive rule only (stepper.cpp): the step of Eqs. 98-100 divided by the growth of
    // |v|max the last step's trend predicts over the next step (Eq. 99's dt ~ 1/|v|max), a
    // step redone only if its end asks for less than redo_fraction of it (then redone with
    // the step asked for), and dt_stick while |v|max <= K and no touching pair slid.
    double dt_stick = 0.75;      // stick-phase step, model time; below the measured step limit
                                 // 2/omega_max of the loaded lattice (lsm-runner checks it)
    double redo_fraction = 0.5;  // redo when the end's step < redo_fraction x the step used
    double rise_factor = 0.35;   // while |v|max grows, the step is this fraction of the
                                 // predicted one (the paper's rule halves and redoes nearly
                                 // every such step); 0.35 keeps the default flat fault's
                                 // energy error at the paper rule's (docs/VALIDATION.md §7)
    double stick_after = 100.0;  // dt_stick only after this much quiet model time (|v|max <= K,
                                 // nothing slid): ~6.4 M/nu, an arrest's ringing has given
                                 // 99.8 % of its energy to viscosity (Eq. 9) by then
};

struct TimeParams {
    DtPolicy policy = DtPolicy::fixed;
    double dt = 0.1;  // fixed policy: the step; adaptive: the first step. Stable below
                      // 2/sqrt(6) (lattice vibration limit)
    AdaptiveParams adaptive;
};

// Blow-up detection (the run stops with a NumericalFailure).
struct LimitParams {
    double max_energy_error =
        0.5;                  // energy error (docs/MODEL.md, "Energy ledger") treated as runaway
    double max_speed = 10.0;  // particle speed treated as blow-up, r0 per model time
};

struct Params {
    GeometryParams geometry;
    MaterialParams material;
    LoadingParams loading;
    FrictionParams friction;
    TimeParams time;
    LimitParams limits;
};

// The largest angular frequency of the bonded lattice is sqrt(6) (k = M = 1): velocity
// Verlet is unstable for dt > 2/sqrt(6) (docs/MODEL.md, "Units and interactions").
inline constexpr double kLatticeDtLimit = 0.8164965809277260;

// Eq. 92: normal force per edge particle, model units, for sigma_n in MPa.
// F_n = 9 / (4 sqrt 3) * sigma_n / (rho Vp^2) * r0.
double normal_force_from_mpa(double sigma_n_mpa, double rho_kg_m3, double vp_km_s);

// Eq. 38: largest half step for which the Cundall shear spring is stable.
inline double cundall_max_half_step(double ks, double c, double mass = 1.0) {
    return 2.0 * c * std::sqrt(mass / (2.0 * ks));
}

// Model P-wave speed of the triangular lattice with k = M = r0 = 1: sqrt(9/8).
inline double model_vp() {
    return 1.0606601717798212;
}

const char* to_string(FrictionMethod m);
const char* to_string(LoadMode m);
const char* to_string(DtPolicy p);
const char* to_string(DtRule r);

}  // namespace lsm
