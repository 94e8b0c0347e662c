// The simulator: Model (fixed), State (checkpointed), Workspace (scratch) and the step of
// Table V. The stepper knows no file format and does no I/O.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "lsm/friction.hpp"
#include "lsm/lattice.hpp"
#include "lsm/workspace.hpp"

namespace lsm {

// Raised when the numbers stop meaning anything (NaN/Inf); names step, time and cause.
struct NumericalFailure : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// What the step saw at time t (the middle of the step, where bonds break): the quantities
// the runner samples. Recomputed every step; not state.
struct Observables {
    double time = 0.0;
    double dt = 0.0;            // the step taken from t
    double E_ke = 0.0;          // Eq. 68 at v(t), all particles
    double E_p = 0.0;           // Eq. 69 at x(t), after breaks
    double energy_error = 0.0;  // docs/MODEL.md, "Energy ledger"
    double mu_f = 0.0;          // Eq. 95, resisting shear > 0
    double plate_normal = 0.0;  // mean normal force per plate particle, 1/2 (F1 - F2).z
    double plate_shear = 0.0;   // mean shear force per plate particle, -1/2 (F1 - F2).x
    double top_z = 0.0;         // plate positions (rows are rigid)
    double bottom_z = 0.0;
    double vmax = 0.0;          // max |v(t)| over free particles
    std::int32_t contacts = 0;  // touching unbonded pairs
    bool loaded = false;        // plate_normal above half the target load: mu_f meaningful
    // Checkpoints store and digest these bytes whole: padding made explicit and zero, so that
    // the same run writes the same bytes (the 3 padding bytes were indeterminate).
    std::uint8_t zero_padding[3] = {0, 0, 0};
};
static_assert(sizeof(Observables) == 11 * sizeof(double) + 8, "Observables has hidden padding");

// The loaded rule, in one place: mu_f (Eq. 95) is meaningful once the mean normal force per
// plate particle exceeds half the applied load (Eq. 92's normal_force; with a loading schedule,
// half the smallest load it applies); before that the plates are still being pressed together.
inline bool normal_load_reached(const Model& m, double plate_normal) {
    return plate_normal > 0.5 * m.normal_force * m.smallest_load_ratio;
}

// Raised by Simulation::set_state for a State that cannot belong to the Model.
struct InvalidState : std::invalid_argument {
    using std::invalid_argument::invalid_argument;
};

// Why `s` cannot be the State of a run of `m`, or "" if it can (state_check.cpp): sizes, index
// ranges and order, finiteness, rigid plates, speeds under limits.max_speed, dt in range.
std::string state_mismatch(const Model& m, const State& s);

// Particle p's viscous work over a half kick of length h (Eqs. 72-73, nuh = nu h): F_v = -nu v
// at the kick's instant (v_end if implicit, else v_start) against the mid-point velocity; 0 on
// the plates (is_free 0: driven, not damped).
inline double viscous_term(double nuh, bool implicit, double vxs, double vzs, double vx, double vz,
                           double is_free) {
    const double vtx = implicit ? vx : vxs;
    const double vtz = implicit ? vz : vzs;
    const double e = nuh * (vtx * 0.5 * (vxs + vx) + vtz * 0.5 * (vzs + vz));
    return is_free != 0.0 ? e : 0.0;
}

class Simulation {
  public:
    explicit Simulation(Scene scene);

    // One step: x(t), v(t) -> x(t + dt), v(t + dt) (Table V, see stepper.cpp).
    void step();

    const Model& model() const { return model_; }
    const State& state() const { return state_; }
    const Observables& observables() const { return obs_; }
    const Workspace& workspace() const { return ws_; }
    const FrictionSolver& friction_solver() const { return *friction_; }
    // Replace the State (e.g. from a checkpoint); the Workspace is rebuilt from it. Throws
    // InvalidState (naming the reason) if state_mismatch() finds one.
    void set_state(State s);
    // The observables of the step that led to a checkpointed State (reporting only).
    void restore_observables(const Observables& o) { obs_ = o; }

  private:
    // Which instant the viscous force of a half kick is taken at: v(t) known (the half step
    // leaving t) or v(t + dt) solved for (the half step arriving at t + dt).
    enum class Viscosity { explicit_, implicit };
    // Mean force of the block on one particle of the top (1) and bottom (2) plate (Eq. 83).
    struct PlateForces {
        double x1 = 0.0, z1 = 0.0, x2 = 0.0, z2 = 0.0;
    };
    PlateForces plate_forces() const;
    void compute_forces();
    void forces_at_current_positions();
    // The plates' accelerations: z of both (Eqs. 81-82), and x of the top plate driven by the
    // machine spring (0 when rigid), at the kick's instant.
    struct PlateAccel {
        double top = 0.0, bottom = 0.0;  // z
        double top_x = 0.0;              // x, machine spring only
        double spring = 0.0;             // spring force per top plate particle, model units
        double load_speed = 0.0;         // the load point's speed, model units
    };
    PlateAccel plate_accelerations(double fn, Viscosity viscosity) const;
    // The loading schedule over the step [t, t + dt] (loading.schedule): the plates'
    // horizontal speed set to V(t + dt/2), the normal force of each half kick's instant.
    void drive_for_step(double t, double dt);
    // The half kick and its stages (stepper.cpp).
    void kick(double h, Viscosity viscosity);
    void free_kick(double h, Viscosity viscosity);
    void plate_kick(double h, const PlateAccel& a);
    // The machine spring (docs/MODEL.md, "Machine stiffness"): its extension at the current
    // positions and a load point displacement u (r0), its stored energy now.
    double spring_extension(double u) const { return u - state_.top_plate_shift; }
    double spring_energy() const;
    void machine_for_step(double t, double dt);
    void solve_friction(double h);
    void apply_friction(double h);
    void break_bonds();
    double adaptive_dt(double dt_used);
    double predictive_dt(double dt_used, double asked, bool slid);
    struct StepChoice {
        double next = 0.0;   // the step after this one
        double retry = 0.0;  // > 0: redo this step with it
    };
    StepChoice choose_next_step(double dt, int redos);
    void take_return_point();  // saved_ for an adaptive step that may be redone
    void roll_back_step();     // back to the start of the step under way, to redo it
    void record_dt(double dt);
    void drift(double dt);
    void check_limits() const;           // NaN/Inf, runaway energy, speed, plates: NumericalFailure
    std::string plates_failure() const;  // the plates no longer hold the lattice: why ("" if not)
    // The energy ledger's bookings (energy_ledger.cpp).
    void book_initial_energy();
    void book_friction_heat(double h);
    void book_viscous_work(double h, Viscosity viscosity);
    double viscous_nuh(double h) const;  // nu h of Eqs. 72-73's terms
    void book_plate_work(double h, const PlateAccel& a);
    void book_theoretical_heat(double h);
    void book_fault_slip(double dt);
    void observe_and_book(double dt);

    Model model_;
    State state_;
    Workspace ws_;
    std::unique_ptr<FrictionSolver> friction_;
    FrictionOutput friction_out_;
    FrictionPairs pair_scratch_;
    Observables obs_;
    // The adaptive redo's return point (roll_back_step). The paper's rule redoes ~15 % of its
    // steps, so saved_ is the start of every step. The predictive rule redoes about one step
    // in 300,000 (docs/VALIDATION.md §7): saved_ is then taken only every rewind_interval_
    // steps and a redo replays the steps since then (stepping is deterministic: the replay
    // repeats them bit for bit), which saves the State copy of every step (~5 % of a
    // flat-fault step). Neither choice changes a result: the interval is not State.
    State saved_;
    std::int64_t saved_step_ = -1;  // State::step of saved_ (-1: none usable)
    std::int64_t rewind_interval_ = 1;
    bool replaying_ = false;  // inside a redo's replay: take no return point
    // What the step's rules read of its start (the adaptive memory, the friction counters):
    // small copies taken at every step in both modes.
    DtRecord start_dt_;
    FrictionCounters start_friction_;
    bool forces_valid_ = false;         // Workspace forces/contacts belong to the current State
    const double* response_ = nullptr;  // the response c of the half kick under way (free_kick)
    double E_p_ = 0.0;  // potential energy at the current positions (bonds as of now)
    // The drive of the step under way, all functions of the model time (drive_for_step):
    // F_n at the step's start and end (Eq. 92), |V| (model units) for E_th (Eq. 96).
    double fn_start_ = 0.0, fn_end_ = 0.0, drive_speed_ = 0.0;
    // With a machine spring (machine_for_step): the load point's displacement (r0) and speed
    // (model units) at the step's start and end.
    double load_start_ = 0.0, load_end_ = 0.0, load_speed_start_ = 0.0, load_speed_end_ = 0.0;
};

}  // namespace lsm
