#include "lsm/stepper.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "lsm/contacts.hpp"
#include "lsm/forces.hpp"

namespace lsm {

Simulation::Simulation(Scene scene)
    : model_(std::move(scene.model)),
      state_(std::move(scene.state)),
      friction_(make_friction_solver(model_)) {
    fn_start_ = fn_end_ = model_.normal_force;
    drive_speed_ = model_.plate_speed;
    set_state(std::move(state_));
}

// The loading schedule's drive over [t, t + dt]. The plates move at V(t + dt/2) through the
// step (the drift then moves them by the exact integral of V over the step where V is linear,
// as in a ramp), so a step across a segment boundary sees the mean of the two speeds; the
// drive supplies the plates' change of kinetic energy, booked in W_H (the ledger stays
// closed). The normal force follows sigma_n at each half kick's instant (Eq. 92).
void Simulation::drive_for_step(double t, double dt) {
    const LoadingParams& l = model_.params.loading;
    const double v = load_at(l, t + 0.5 * dt).plate_speed_vp * model_vp();
    drive_speed_ = std::abs(v);
    fn_start_ = normal_force_from_mpa(load_at(l, t).sigma_n_mpa, l.rho_kg_m3, l.vp_km_s);
    fn_end_ = normal_force_from_mpa(load_at(l, t + dt).sigma_n_mpa, l.rho_kg_m3, l.vp_km_s);
    double dE = 0.0;
    auto set_row = [&](const std::vector<std::int32_t>& plate, double speed) {
        for (std::int32_t p : plate) {
            double& vx = state_.vx[static_cast<std::size_t>(p)];
            if (vx == speed) continue;
            dE += 0.5 * model_.mass * (speed * speed - vx * vx);
            vx = speed;
        }
    };
    if (!model_.compliant_machine()) set_row(model_.top_plate, v);  // else: the spring drives it
    set_row(model_.bottom_plate, -v);
    if (dE != 0.0) state_.ledger.W_H += dE;
}

// The machine spring over [t, t + dt]: the load point's displacement and speed at both ends
// (pure functions of t, lsm::load_point_displacement and load_at), for the two half kicks.
void Simulation::machine_for_step(double t, double dt) {
    const LoadingParams& l = model_.params.loading;
    load_start_ = load_point_displacement(l, t) * model_vp();
    load_end_ = load_point_displacement(l, t + dt) * model_vp();
    load_speed_start_ = load_at(l, t).plate_speed_vp * model_vp();
    load_speed_end_ = load_at(l, t + dt).plate_speed_vp * model_vp();
}

// 1/2 K e^2 over the top plate row: n_x particles, each pulled by K e (docs/MODEL.md,
// "Machine stiffness"); 0 without a spring.
double Simulation::spring_energy() const {
    if (!model_.compliant_machine() || model_.top_plate.empty()) return 0.0;
    const double u = load_point_displacement(model_.params.loading, state_.time) * model_vp();
    const double e = spring_extension(u);
    return 0.5 * static_cast<double>(model_.top_plate.size()) * model_.machine_stiffness * e * e;
}

void Simulation::set_state(State s) {
    if (const std::string why = state_mismatch(model_, s); !why.empty())
        throw InvalidState("the State does not fit the model: " + why);
    state_ = std::move(s);
    const auto n = static_cast<std::size_t>(model_.n);
    for (auto* v : {&ws_.fx, &ws_.fz, &ws_.vx_start, &ws_.vz_start, &ws_.response, &ws_.scratch})
        v->assign(n, 0.0);
    ws_.response_damp = std::numeric_limits<double>::quiet_NaN();  // response to be written
    ws_.is_free.resize(n);
    for (std::size_t p = 0; p < n; ++p)
        ws_.is_free[p] = model_.kind[p] == ParticleKind::free ? 1.0 : 0.0;
    ws_.surface_dirty = true;
    ws_.candidates_valid = false;
    refresh_bond_mask(model_, state_, ws_);
    forces_valid_ = false;
    saved_step_ = -1;  // a redo never returns to before a State set from outside
    rewind_interval_ = 1;
}

// Contacts, friction memory alignment and elastic forces at the current positions.
void Simulation::forces_at_current_positions() {
    update_contacts(model_, state_,
                    ws_);  // unbonded touching pairs (docs/MODEL.md, "Units and interactions")
    if (friction_->method() != FrictionMethod::none)  // friction memory follows its pairs
        align_pair_memory(ws_.contacts, state_.pairs, pair_scratch_);
    compute_forces();  // F_I with every bond intact at this instant (Eqs. 5-6)
}

// ---------------------------------------------------------------------------------------
// The step (Table V, docs/MODEL.md, "Time integration"), from one synchronised time to the next.
// State on entry: x(t), v(t), bonds broken at t. The step runs the second half of Table V's step at
// t and the first half of the one at t + dt:
//   F_I(t+) -> v(t + dt/2) (F_v(t) = -nu v(t) known; friction) -> x(t + dt) ->
//   F_I(t + dt-) -> v(t + dt) (viscosity implicit; friction) -> bonds break at t + dt ->
//   ledger -> dt for the next step (Eqs. 98-100; a step whose end asks for a smaller dt than
//   it used is redone from its start with half the step, leaving no trace).
// ---------------------------------------------------------------------------------------
void Simulation::step() {
    if (!forces_valid_) {  // F_I(t+) at x(t): bonds of time t already broken
        forces_at_current_positions();
        forces_valid_ = true;
    }
    if (state_.step == 0 && state_.ledger.E0 == 0.0) book_initial_energy();
    const bool adaptive = model_.params.time.policy == DtPolicy::adaptive;
    double dt = state_.dt.next;
    int redos = 0;
    if (adaptive) take_return_point();
    const bool scheduled = !model_.params.loading.schedule.empty();
    const bool compliant = model_.compliant_machine();
    for (;;) {
        if (scheduled) drive_for_step(state_.time, dt);    // V, F_n of this step
        if (compliant) machine_for_step(state_.time, dt);  // the load point's motion
        book_theoretical_heat(0.5 * dt);                   // E_th over [t, t + dt/2] with N(t)
        kick(0.5 * dt, Viscosity::explicit_);              // v(t + dt/2), Table V second half
        drift(dt);                                         // x(t + dt) = x(t) + dt v(t + dt/2)
        book_fault_slip(dt);                               // the faces' relative displacement
        forces_at_current_positions();                     // F_I(t + dt-)
        kick(0.5 * dt, Viscosity::implicit);               // v(t + dt): Tables I, IV
        break_bonds();                                     // Eq. 2 at t + dt: E_f, F_I(t + dt+)
        state_.time += dt;
        observe_and_book(dt);             // ledger, mu_f, energy error at t + dt
        book_theoretical_heat(0.5 * dt);  // E_th over [t + dt/2, t + dt]
        if (!adaptive) break;
        const StepChoice choice = choose_next_step(dt, redos);
        if (choice.retry > 0.0) {
            ++redos;
            roll_back_step();
            dt = choice.retry;
            continue;
        }
        state_.dt.next = choice.next;
        break;
    }
    record_dt(dt);
    state_.step += 1;
}

// The adaptive rule at the end of a step of length dt: the next step, and the step to redo
// this one with (0: the step is kept). `redos`: times this step was redone already.
Simulation::StepChoice Simulation::choose_next_step(double dt, int redos) {
    const AdaptiveParams& ap = model_.params.time.adaptive;
    if (ap.rule == DtRule::paper) {
        const double next = adaptive_dt(dt);
        // Paper: "If at the end of a time step the calculated increment decreases, a value
        // that was too large was used: the step is halved and recomputed."
        return {next, next < dt && 0.5 * dt >= ap.dt_min ? 0.5 * dt : 0.0};
    }
    constexpr int kMaxRedos = 4;  // redos of one step at most
    const bool slid = state_.friction.sliding_pairs != start_friction_.sliding_pairs ||
                      state_.friction.bouncing_pairs != start_friction_.bouncing_pairs;
    const double asked = adaptive_dt(dt);  // Eqs. 98-100 at the end of this step
    const double next = predictive_dt(dt, asked, slid);
    // Redone only if far too large, and then with the step the end asked for (at most
    // kMaxRedos times: the steps asked for fall strictly, but need not reach dt_min).
    const bool redo = asked < ap.redo_fraction * dt && dt > ap.dt_min && redos < kMaxRedos;
    return {next, redo ? asked : 0.0};
}

// The start of an adaptive step: what its rules read of it, and the return point of a redo
// (saved_, stepper.hpp): every step under the paper's rule; under the predictive rule every
// rewind_interval_ steps, the interval doubling up to kMaxRewindInterval while no step is
// redone (redone steps cluster, in the onset of a slip: then the copy is taken every step).
void Simulation::take_return_point() {
    constexpr std::int64_t kMaxRewindInterval = 64;
    start_dt_ = state_.dt;
    start_friction_ = state_.friction;
    if (replaying_) return;
    const bool every_step = model_.params.time.adaptive.rule == DtRule::paper;
    if (every_step || saved_step_ < 0 || state_.step - saved_step_ >= rewind_interval_) {
        if (!every_step && saved_step_ >= 0)
            rewind_interval_ = std::min(2 * rewind_interval_, kMaxRewindInterval);
        saved_ = state_;
        saved_step_ = state_.step;
    }
}

// Back to the State at the start of the step under way, exactly: ledger, friction memory,
// counters, all; only the count of redone steps goes on. From an older return point the steps
// since are replayed (each with the step its predecessor chose, as they were taken: none of
// them was redone, since a redo moves the return point to its own step); the step's start
// then becomes the return point, and the interval starts again from one step.
void Simulation::roll_back_step() {
    const std::int64_t redone = state_.dt.redone + 1;
    const std::int64_t this_step = state_.step;
    state_ = saved_;
    ws_.surface_dirty = true;  // bonds broken in the undone steps are intact again
    refresh_bond_mask(model_, state_, ws_);
    forces_at_current_positions();
    if (state_.step != this_step) {
        replaying_ = true;
        while (state_.step < this_step) step();
        replaying_ = false;
        saved_ = state_;
        saved_step_ = this_step;
    }
    rewind_interval_ = 1;
    state_.dt.redone = redone;
    start_dt_ = state_.dt;
    start_friction_ = state_.friction;
}

void Simulation::compute_forces() {
    E_p_ = compute_elastic_forces(model_, state_, ws_);
}

// Rigid plates (Fig. 6): each plate row moves as one body in z, pressed inward by the normal
// load; horizontally the rows move at the prescribed +-V. F_bar is the mean force exerted by
// the block on one plate particle (Eq. 83).
//   independent (Eq. 82): each plate on its own, M a = F_bar.z -+ F_n;
//   symmetric   (Eq. 81): dF = F_n - (F_bar1 - F_bar2).z / 2, M a_top = -dF, M a_bottom = +dF.
Simulation::PlateForces Simulation::plate_forces() const {
    PlateForces f;
    const Model& m = model_;
    for (std::int32_t p : m.top_plate) {
        f.x1 += ws_.fx[static_cast<std::size_t>(p)];
        f.z1 += ws_.fz[static_cast<std::size_t>(p)];
    }
    for (std::int32_t p : m.bottom_plate) {
        f.x2 += ws_.fx[static_cast<std::size_t>(p)];
        f.z2 += ws_.fz[static_cast<std::size_t>(p)];
    }
    f.x1 /= static_cast<double>(m.top_plate.size());
    f.z1 /= static_cast<double>(m.top_plate.size());
    f.x2 /= static_cast<double>(m.bottom_plate.size());
    f.z2 /= static_cast<double>(m.bottom_plate.size());
    return f;
}

// With a machine spring the top plate row is also one rigid body in x: M a = F_bar1.x + K e,
// e the spring's extension at the kick's instant (the load point at t for the half step
// leaving t, at t + dt for the one arriving there; the plate at the current positions).
Simulation::PlateAccel Simulation::plate_accelerations(double fn, Viscosity viscosity) const {
    PlateAccel a;
    if (model_.top_plate.empty() || model_.bottom_plate.empty()) return a;
    const PlateForces pf = plate_forces();
    const double f1 = pf.z1, f2 = pf.z2;
    if (model_.params.loading.mode == LoadMode::independent) {
        a.top = (f1 - fn) / model_.mass;
        a.bottom = (f2 + fn) / model_.mass;
    } else {
        const double dF = fn - 0.5 * (f1 - f2);
        a.top = -dF / model_.mass;
        a.bottom = dF / model_.mass;
    }
    if (model_.compliant_machine()) {
        const bool leaving = viscosity == Viscosity::explicit_;
        a.spring = model_.machine_stiffness * spring_extension(leaving ? load_start_ : load_end_);
        a.load_speed = leaving ? load_speed_start_ : load_speed_end_;
        a.top_x = (pf.x1 + a.spring) / model_.mass;
    }
    return a;
}

// One half kick of length h (Table V): frictionless velocities, the plates, then friction on
// the touching pairs, and the energy the half step moves booked in the ledger. The ledger books
// every non-conservative force's work over the half step as F . (h v_mid), v_mid = (v_start +
// v_end)/2: with forces constant over the half step this equals the kinetic-energy change
// exactly, so the energy error measures only the integrator's potential-energy quadrature
// (Eqs. 72-73, 76-77, 79-80 in this form).
void Simulation::kick(double h, Viscosity viscosity) {
    // F_n (Eq. 92) at the kick's instant: t for the half step leaving t, t + dt for the other.
    const PlateAccel a =
        plate_accelerations(viscosity == Viscosity::explicit_ ? fn_start_ : fn_end_, viscosity);
    free_kick(h, viscosity);  // v_end without friction, v_start kept
    plate_kick(h, a);         // plates: x prescribed (or spring-driven), z load-controlled
    // Friction (docs/MODEL.md, "Friction"): only touching unbonded pairs, and only when mu > 0.
    if (friction_->method() != FrictionMethod::none && model_.mu() > 0.0 && !ws_.contacts.empty()) {
        solve_friction(h);      // f of every touching pair (Tables II-IV)
        apply_friction(h);      // v_end += h C f t: each pair along its tangent
        book_friction_heat(h);  // Eq. 76 (and what plates absorb, into W_ext)
    }
    book_viscous_work(h, viscosity);  // Eqs. 72-73
    book_plate_work(h, a);            // Eqs. 79-80 (and the load point's work)
}

namespace {
// Block b of a half kick with viscosity (free_kick): the end velocities of its particles and its
// viscous work's sum, in deterministic_sum_of's lanes (particle p in lane p mod 8, ascending).
template <bool Implicit>
void kick_viscous_block(std::int32_t b, std::int32_t n, double h, double inv_m, double damp,
                        double nu, double nuh, const double* __restrict vxs,
                        const double* __restrict vzs, const double* __restrict fx,
                        const double* __restrict fz, const double* __restrict is_free,
                        double* __restrict vx, double* __restrict vz, double* partial) {
    const auto one = [&](std::int32_t p) {
        double ex, ez;
        if constexpr (Implicit) {
            ex = (vxs[p] + h * fx[p] * inv_m) * damp;
            ez = (vzs[p] + h * fz[p] * inv_m) * damp;
        } else {
            ex = vxs[p] + h * (fx[p] - nu * vxs[p]) * inv_m;
            ez = vzs[p] + h * (fz[p] - nu * vzs[p]) * inv_m;
        }
        vx[p] = ex;
        vz[p] = ez;
        return viscous_term(nuh, Implicit, vxs[p], vzs[p], ex, ez, is_free[p]);
    };
    double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    const std::int32_t begin = b * kSumBlock, end = std::min(n, (b + 1) * kSumBlock);
    std::int32_t p = begin;
    for (; p + 8 <= end; p += 8) {
#pragma omp simd
        for (std::int32_t l = 0; l < 8; ++l) acc[l] += one(p + l);
    }
    for (int l = 0; p < end; ++p, ++l) acc[l] += one(p);
    partial[b] = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}
}  // namespace

// Frictionless end-of-half-step velocities of every particle, start velocities kept. With
// implicit viscosity (the half step ending at t + dt) F_v = -nu v(t + dt) is linear, so
// v = (v_old + h F_I/M) / (1 + h nu/M) exactly (Table I's fixed point); otherwise F_v(t) =
// -nu v(t) is known. One branch-free (SIMD) loop; the few plate particles are set after it.
// The start velocities are kept by trading buffers, not by a copy: the State's velocities move
// to the start arrays and the end velocities are written into the start arrays' old buffers
// (two streams fewer). The two half kicks of a step trade twice, so between steps the State
// holds its own buffers again (the Python module's views of them stay valid).
void Simulation::free_kick(double h, Viscosity viscosity) {
    const Model& m = model_;
    std::swap(state_.vx, ws_.vx_start);
    std::swap(state_.vz, ws_.vz_start);
    double* vx = state_.vx.data();
    double* vz = state_.vz.data();
    const double* vxs = ws_.vx_start.data();
    const double* vzs = ws_.vz_start.data();
    const bool implicit = viscosity == Viscosity::implicit;
    const double inv_m = 1.0 / m.mass;
    const double damp = implicit ? 1.0 / (1.0 + h * m.viscosity() * inv_m) : 1.0;
    const double nu = m.viscosity();
    const double* fx = ws_.fx.data();
    const double* fz = ws_.fz.data();
    // The response (dv per unit impulse: damp, 0 on plates) of this half kick: the free-particle
    // mask itself when damp is 1 (the explicit half), else an array rewritten only when damp
    // changes (the implicit half of a step as long as the previous: most steps).
    if (!implicit) {
        response_ = ws_.is_free.data();
    } else {
        if (!(std::bit_cast<std::uint64_t>(damp) ==
              std::bit_cast<std::uint64_t>(ws_.response_damp))) {
            const double* is_free = ws_.is_free.data();
            double* r = ws_.response.data();
            parallel_simd_for(m.n, [=](std::int32_t p) { r[p] = is_free[p] != 0.0 ? damp : 0.0; });
            ws_.response_damp = damp;
        }
        response_ = ws_.response.data();
    }
    if (nu == 0.0) {  // no viscous work to book: the end velocities alone
        if (implicit) {
            parallel_simd_for(m.n, [&](std::int32_t p) {
                vx[p] = (vxs[p] + h * fx[p] * inv_m) * damp;
                vz[p] = (vzs[p] + h * fz[p] * inv_m) * damp;
            });
        } else {
            parallel_simd_for(m.n, [&](std::int32_t p) {
                vx[p] = vxs[p] + h * (fx[p] - nu * vxs[p]) * inv_m;
                vz[p] = vzs[p] + h * (fz[p] - nu * vzs[p]) * inv_m;
            });
        }
        return;
    }
    // With viscosity the loop also sums the viscous work (Eqs. 72-73) at these velocities, in
    // deterministic_sum_of's blocks and lanes (parallel.hpp: particle p in lane p mod 8 of
    // block p / kSumBlock, ascending), so that book_viscous_work() need not read the velocities
    // again: it sums again only the blocks in which friction then moved a particle.
    const double nuh = viscous_nuh(h);
    const double* is_free = ws_.is_free.data();
    const std::int32_t n = m.n;
    const std::int32_t nblocks = (n + kSumBlock - 1) / kSumBlock;
    ws_.viscous_partial.resize(static_cast<std::size_t>(nblocks));
    ws_.viscous_stale.assign(static_cast<std::size_t>(nblocks), 0);
    double* partial = ws_.viscous_partial.data();
    const auto block = [=](std::int32_t b) {
        if (implicit)
            kick_viscous_block<true>(b, n, h, inv_m, damp, nu, nuh, vxs, vzs, fx, fz, is_free, vx,
                                     vz, partial);
        else
            kick_viscous_block<false>(b, n, h, inv_m, damp, nu, nuh, vxs, vzs, fx, fz, is_free, vx,
                                      vz, partial);
    };
    if (n >= parallel_min_items()) {
#pragma omp parallel for schedule(static)
        for (std::int32_t b = 0; b < nblocks; ++b) block(b);
    } else {
        for (std::int32_t b = 0; b < nblocks; ++b) block(b);
    }
}

// Plates: x velocity prescribed (kept from the start; the top plate's from its acceleration
// with a machine spring), z from the plate's acceleration; rigid to friction (response 0).
void Simulation::plate_kick(double h, const PlateAccel& a) {
    double* vx = state_.vx.data();
    double* vz = state_.vz.data();
    const bool spring = model_.compliant_machine();
    auto kick_plate = [&](const std::vector<std::int32_t>& plate, bool driven, double ax,
                          double az) {
        for (std::int32_t p : plate) {
            const auto q = static_cast<std::size_t>(p);
            vx[q] = driven ? ws_.vx_start[q] + h * ax : ws_.vx_start[q];
            vz[q] = ws_.vz_start[q] + h * az;  // (response 0 here: free_kick's response_)
        }
    };
    kick_plate(model_.top_plate, spring, a.top_x, a.top);
    kick_plate(model_.bottom_plate, false, 0.0, a.bottom);
}

// The friction solver's f for every touching pair, from the start and frictionless end
// velocities; its time and counters are reported.
void Simulation::solve_friction(double h) {
    State& s = state_;
    HalfStep hs;
    hs.h = h;
    hs.vx_start = ws_.vx_start.data();
    hs.vz_start = ws_.vz_start.data();
    hs.vx_free = s.vx.data();
    hs.vz_free = s.vz.data();
    hs.response = response_;
    const auto t0 = std::chrono::steady_clock::now();
    friction_->solve(model_, ws_.contacts, hs, s.pairs, s.friction, friction_out_);
    ws_.friction_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    s.friction.solves += 1;
    s.friction.pair_solves += static_cast<std::int64_t>(ws_.contacts.size());
    s.friction.largest_system = std::max<std::int64_t>(
        s.friction.largest_system, static_cast<std::int64_t>(ws_.contacts.size()));
}

// Every pair's friction applied before any heat is booked: a particle in several pairs ends
// the half step with the sum, and each pair's heat needs those final velocities.
void Simulation::apply_friction(double h) {
    double* vx = state_.vx.data();
    double* vz = state_.vz.data();
    const double* response = response_;
    std::uint8_t* stale = ws_.viscous_stale.data();  // (sized by free_kick when nu > 0)
    const bool viscous = !ws_.viscous_stale.empty();
    for (std::size_t k = 0; k < ws_.contacts.size(); ++k) {
        const Contact& c = ws_.contacts[k];
        if (viscous) {  // their viscous work's blocks: summed again at the velocities below
            stale[c.i / kSumBlock] = 1;
            stale[c.j / kSumBlock] = 1;
        }
        const double f = friction_out_.f[k];
        vx[c.i] += h * response[c.i] * f * c.tx;
        vz[c.i] += h * response[c.i] * f * c.tz;
        vx[c.j] -= h * response[c.j] * f * c.tx;
        vz[c.j] -= h * response[c.j] * f * c.tz;
    }
}

// Eq. 2: a bond whose length at t exceeds its r_break breaks forever, exactly at t. Its
// stored energy 1/2 k (r - r0)^2 leaves E_p and is booked as fracture energy (Eq. 70).
void Simulation::break_bonds() {
    const Model& m = model_;
    State& s = state_;
    // Only breakable bonds are tested, at their lengths at x(t) as the force pass computed them
    // (forces.hpp, separation()). The force pass counted bonds past their threshold: none, no
    // test (the common step).
    if (ws_.bonds_over_rbreak == 0) return;
    const double L = m.periodic_x ? m.length_x : 0.0;
    const double half_L = m.periodic_x ? 0.5 * m.length_x : std::numeric_limits<double>::infinity();
    bool any = false;
    for (std::int32_t b : m.breakable_bonds) {  // in bond order: deterministic E_f
        const auto q = static_cast<std::size_t>(b);
        if (s.bond_broken[q]) continue;
        const auto i = static_cast<std::size_t>(m.bond_i[q]),
                   j = static_cast<std::size_t>(m.bond_j[q]);
        const double r = separation(s.x[i], s.z[i], s.x[j], s.z[j], L, half_L).r;
        if (r <= m.r_break_of_class[m.bonds[q].break_class]) continue;
        s.bond_broken[q] = 1;
        ws_.bond_limit[static_cast<std::size_t>(ws_.bond_pos[q])] = kBrokenBondLimit;
        s.ledger.E_f += BondLaw{m.k, m.r0}.energy(r);
        s.ledger.bonds_broken += 1;
        any = true;
    }
    if (!any) return;
    ws_.surface_dirty = true;  // new faces: the contact search must look at them next step
    compute_forces();          // F_I(t+)
}

// Eqs. 98-100 from |v|max at the end of the step just taken (obs_.vmax):
//   dt = dt_max                              if |v|max <= K,
//   dt = clamp(dt_gamma, dt_min, dt_max)     otherwise, with
//   dt_gamma = dt0 (1 - gamma) K' / |v|max + gamma dt_gamma(previous),
//   gamma = gamma1 while |v|max grows, gamma2 while it falls.
// Returns the next step and updates the rule's memory in the State.
double Simulation::adaptive_dt(double dt_used) {
    const AdaptiveParams& a = model_.params.time.adaptive;
    DtRecord& r = state_.dt;
    const double v = obs_.vmax;
    const double gamma = v >= r.vmax_prev ? a.gamma1 : a.gamma2;
    const double previous = r.gamma_memory > 0.0 ? r.gamma_memory : dt_used;
    const double dt_gamma =
        v > 0.0 ? a.dt0 * (1.0 - gamma) * a.K_prime / v + gamma * previous : a.dt_max;
    r.gamma_memory = std::min(dt_gamma, a.dt_max);  // bounded memory: no runaway after quiet spells
    r.vmax_prev = v;
    if (v <= a.K) return a.dt_max;
    return std::clamp(dt_gamma, a.dt_min, a.dt_max);
}

// The predictive rule (time.adaptive.rule = predictive): Eqs. 98-100 give `asked`, the step
// for |v|max at the end of the step just taken (dt_used). Eq. 99 tends to dt0 K'/|v|max, so
// if |v|max keeps growing as it did over that step (by g = |v|max / |v|max_prev in dt_used),
// the next step's end would ask for asked / g^(dt/dt_used): the step taken is rise_factor
// times the dt solving dt g^(dt/dt_used) = asked (Newton on ln dt + rate dt = ln asked, a
// concave increasing function, from below: six iterations, a fixed count), so that the end
// of a step rarely asks for less than it used. While |v|max <= K (Eq. 98's stick) the step is
// dt_max, and dt_stick once the run has been quiet (|v|max <= K and no touching pair sliding)
// for stick_after: a creeping fault's sliding friction and an arrest's ringing both lose
// energy fast as the step grows (docs/VALIDATION.md).
double Simulation::predictive_dt(double dt_used, double asked, bool slid) {
    const AdaptiveParams& a = model_.params.time.adaptive;
    const double v = obs_.vmax;
    DtRecord& r = state_.dt;
    r.quiet_time = v <= a.K && !slid ? start_dt_.quiet_time + dt_used : 0.0;
    if (v <= a.K) return r.quiet_time >= a.stick_after ? a.dt_stick : a.dt_max;
    const double v_prev = start_dt_.vmax_prev;  // the rule's memory at the start of the step
    if (!(v_prev > 0.0) || v <= v_prev) return asked;
    const double rate = std::log(v / v_prev) / dt_used;  // growth of ln |v|max per unit time
    const double target = std::log(asked);
    double dt = asked / (1.0 + rate * asked);  // below the root: ln(1 + y) >= y / (1 + y)
    for (int k = 0; k < 6; ++k) dt -= (std::log(dt) + rate * dt - target) / (1.0 / dt + rate);
    dt *= a.rise_factor;
    return std::clamp(dt, a.dt_min, a.dt_max);
}

void Simulation::record_dt(double dt) {
    DtRecord& r = state_.dt;
    r.min = state_.step == 0 ? dt : std::min(r.min, dt);
    r.max = std::max(r.max, dt);
    r.max_precision_factor =
        std::max(r.max_precision_factor, obs_.vmax * dt / model_.r0);  // Eq. 67
    // Log bins from 0.01 to 1 (12 bins): model time spent at each dt.
    const double u = (std::log10(dt) + 2.0) / 2.0 * DtRecord::kBins;
    const int bin = std::clamp(static_cast<int>(std::floor(u)), 0, DtRecord::kBins - 1);
    r.histogram[bin] += dt;
}

void Simulation::drift(double dt) {
    const Model& m = model_;
    State& s = state_;
    double* x = s.x.data();
    double* z = s.z.data();
    const double* vx = s.vx.data();
    const double* vz = s.vz.data();
    const double L = m.length_x;
    const bool periodic = m.periodic_x;
    parallel_simd_for(m.n, [&](std::int32_t p) {
        const double xn = x[p] + dt * vx[p];
        // the wrap as selects, so that the loop vectorises (the same values as branches)
        x[p] = !periodic ? xn : (xn >= L ? xn - L : (xn < 0.0 ? xn + L : xn));
        z[p] += dt * vz[p];
    });
    // The top plate's unwrapped displacement (its row is rigid: one velocity).
    if (!m.top_plate.empty()) s.top_plate_shift += dt * vx[m.top_plate.front()];
}

// Blow-up detection after every step: NaN/Inf, runaway energy, particles faster than any
// wave the lattice carries. The State is left as it is (not checkpointed by the runner).
void Simulation::check_limits() const {
    const LimitParams& lim = model_.params.limits;
    std::ostringstream msg;
    msg << "numerical failure at step " << static_cast<std::uint64_t>(state_.step) + 1
        << ", t = " << state_.time << ": ";
    if (!std::isfinite(obs_.E_ke))
        msg << "non-finite kinetic energy (velocities)";
    else if (!std::isfinite(obs_.E_p))
        msg << "non-finite potential energy (positions)";
    else if (!std::isfinite(obs_.energy_error))
        msg << "non-finite energy error";
    else if (obs_.energy_error > lim.max_energy_error)
        msg << "energy error " << obs_.energy_error
            << " exceeds limits.max_energy_error = " << lim.max_energy_error
            << " (runaway energy; dt " << obs_.dt << ")";
    else if (obs_.vmax > lim.max_speed)
        msg << "particle speed " << obs_.vmax << " exceeds limits.max_speed = " << lim.max_speed
            << " (dt " << obs_.dt << ")";
    else if (const std::string plates = plates_failure(); !plates.empty())
        msg << plates;
    else
        return;
    throw NumericalFailure(msg.str());
}

// The plates hold the lattice between them (Fig. 6): a plate that outruns limits.max_speed, the
// plates passing each other, or a particle beyond a plate row means the lattice gave way under
// the normal load or the shear (each alone is cheap; the last is a pass over z, taken every
// kLatticeCheckEvery steps). The energy ledger does not see this: the load's work on a plate in
// free flight is booked as W_ext, so the energy error stays small. "" if none.
std::string Simulation::plates_failure() const {
    const Model& m = model_;
    const State& s = state_;
    if (m.top_plate.empty() || m.bottom_plate.empty()) return "";
    constexpr std::int64_t kLatticeCheckEvery = 32;
    const auto top = static_cast<std::size_t>(m.top_plate.front());
    const auto bottom = static_cast<std::size_t>(m.bottom_plate.front());
    const double max_speed = m.params.limits.max_speed;
    const double v_top = std::hypot(s.vx[top], s.vz[top]);
    const double v_bottom = std::hypot(s.vx[bottom], s.vz[bottom]);
    const bool crossed = !(s.z[top] > s.z[bottom]);
    double lo = s.z[top], hi = s.z[bottom];
    bool beyond = false;
    if (!(v_top > max_speed || v_bottom > max_speed || crossed) &&
        s.step % kLatticeCheckEvery == 0) {
        const double* z = s.z.data();
#pragma omp simd reduction(min : lo) reduction(max : hi)
        for (std::int32_t p = 0; p < m.n; ++p) {
            lo = std::min(lo, z[p]);
            hi = std::max(hi, z[p]);
        }
        beyond = hi > s.z[top] || lo < s.z[bottom];
    }
    if (!(v_top > max_speed || v_bottom > max_speed || crossed || beyond)) return "";
    std::ostringstream msg;  // (only now: a stream costs more to make than the checks)
    if (v_top > max_speed)
        msg << "the top plate's speed " << v_top << " exceeds limits.max_speed = " << max_speed;
    else if (v_bottom > max_speed)
        msg << "the bottom plate's speed " << v_bottom
            << " exceeds limits.max_speed = " << max_speed;
    else if (crossed)
        msg << "the top plate (z = " << s.z[top]
            << ") has passed the bottom plate (z = " << s.z[bottom] << ")";
    else
        msg << "a particle lies beyond a plate row (particles from z = " << lo << " to " << hi
            << ", the plates at " << s.z[bottom] << " and " << s.z[top] << ")";
    msg << ": the lattice between the plates gave way under their load (F_n = " << fn_end_
        << " per plate particle, Eq. 92) and the shear they drive";
    return msg.str();
}

}  // namespace lsm
