#include "lsm/stepper.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "lsm/contacts.hpp"
#include "lsm/forces.hpp"

namespace lsm {

Simulation::Simulation(Scene scene)
    : model_(std::move(scene.model)),
      state_(std::move(scene.state)),
      friction_(make_friction_solver(model_)) {
    set_state(std::move(state_));
}

void Simulation::set_state(State s) {
    if (const std::string why = state_mismatch(model_, s); !why.empty())
        throw InvalidState("the State does not fit the model: " + why);
    state_ = std::move(s);
    const auto n = static_cast<std::size_t>(model_.n);
    for (auto* v : {&ws_.fx, &ws_.fz, &ws_.vx_start, &ws_.vz_start, &ws_.response, &ws_.scratch})
        v->assign(n, 0.0);
    ws_.surface_dirty = true;
    ws_.candidates_valid = false;
    refresh_bond_mask(model_, state_, ws_);
    forces_valid_ = false;
}

// Contacts, friction memory alignment and elastic forces at the current positions.
void Simulation::forces_at_current_positions() {
    update_contacts(model_, state_, ws_);             // unbonded touching pairs (SPEC §1)
    if (friction_->method() != FrictionMethod::none)  // friction memory follows its pairs
        align_pair_memory(ws_.contacts, state_.pairs, pair_scratch_);
    compute_forces();  // F_I with every bond intact at this instant (Eqs. 5-6)
}

// ---------------------------------------------------------------------------------------
// The step (Table V, SPEC §2), from one synchronised time to the next. State on entry:
// x(t), v(t), bonds broken at t. The step runs the second half of Table V's step at t and
// the first half of the one at t + dt:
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
    if (state_.step == 0 && state_.ledger.E0 == 0.0) {  // E0: the initial mechanical energy
        for (std::int32_t p = 0; p < model_.n; ++p) {
            const auto q = static_cast<std::size_t>(p);
            ws_.scratch[q] =
                0.5 * model_.mass * (state_.vx[q] * state_.vx[q] + state_.vz[q] * state_.vz[q]);
        }
        state_.ledger.E0 = deterministic_sum(ws_, model_.n, ws_.scratch.data()) + E_p_;
    }
    const bool adaptive = model_.params.time.policy == DtPolicy::adaptive;
    double dt = state_.dt.next;
    if (adaptive) saved_ = state_;
    for (;;) {
        book_theoretical_heat(0.5 * dt);               // E_th over [t, t + dt/2] with N(t)
        kick(0.5 * dt, /*implicit_viscosity=*/false);  // v(t + dt/2), Table V second half
        drift(dt);                                     // x(t + dt) = x(t) + dt v(t + dt/2)
        book_fault_slip(dt);                           // the faces' relative displacement
        forces_at_current_positions();                 // F_I(t + dt-)
        kick(0.5 * dt, /*implicit_viscosity=*/true);   // v(t + dt): Tables I, IV
        break_bonds();                                 // Eq. 2 at t + dt: E_f, F_I(t + dt+)
        state_.time += dt;
        observe(dt);                      // ledger, mu_f, energy error at t + dt
        book_theoretical_heat(0.5 * dt);  // E_th over [t + dt/2, t + dt]
        if (!adaptive) break;
        const double next = adaptive_dt(dt);
        // Paper: "If at the end of a time step the calculated increment decreases, a value
        // that was too large was used: the step is halved and recomputed."
        if (next < dt && 0.5 * dt >= model_.params.time.adaptive.dt_min) {
            const std::int64_t redone = state_.dt.redone + 1;
            state_ = saved_;  // exact roll-back: ledger, friction memory, counters, all
            state_.dt.redone = redone;
            ws_.surface_dirty = true;  // bonds broken in the undone step are intact again
            refresh_bond_mask(model_, state_, ws_);
            forces_at_current_positions();
            dt *= 0.5;
            continue;
        }
        state_.dt.next = next;
        break;
    }
    record_dt(dt);
    state_.step += 1;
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

void Simulation::plate_accelerations(double& a_top, double& a_bottom) const {
    a_top = a_bottom = 0.0;
    if (model_.top_plate.empty() || model_.bottom_plate.empty()) return;
    const PlateForces pf = plate_forces();
    const double f1 = pf.z1, f2 = pf.z2;
    const double fn = model_.normal_force;
    if (model_.params.loading.mode == LoadMode::independent) {
        a_top = (f1 - fn) / model_.mass;
        a_bottom = (f2 + fn) / model_.mass;
    } else {
        const double dF = fn - 0.5 * (f1 - f2);
        a_top = -dF / model_.mass;
        a_bottom = dF / model_.mass;
    }
}

// One half kick of length h. The ledger books every non-conservative force's work over the
// half step as F . (h v_mid), v_mid = (v_start + v_end)/2: with forces constant over the half
// step this equals the kinetic-energy change exactly, so the energy error measures only the
// integrator's potential-energy quadrature (Eqs. 72-73, 76-77, 79-80 in this form).
void Simulation::kick(double h, bool first) {  // first: implicit viscosity (first half)
    const Model& m = model_;
    State& s = state_;
    double* vx = s.vx.data();
    double* vz = s.vz.data();
    double* vxs_w = ws_.vx_start.data();
    double* vzs_w = ws_.vz_start.data();
    double a_top = 0.0, a_bottom = 0.0;
    plate_accelerations(a_top, a_bottom);

    // Frictionless end-of-half-step velocities. First half: F_v(t) = -nu v(t) is implicit and
    // linear, so v(t) = (v_old + h F_I/M) / (1 + h nu/M) exactly (Table I's fixed point).
    // Every particle takes the free-particle update in one branch-free (SIMD) loop that also
    // keeps the start velocities; the few plate particles are then set from those.
    const double inv_m = 1.0 / m.mass;
    const double damp = first ? 1.0 / (1.0 + h * m.viscosity * inv_m) : 1.0;
    const double nu = m.viscosity;
    const double* fx = ws_.fx.data();
    const double* fz = ws_.fz.data();
    double* response = ws_.response.data();
    if (first) {
        parallel_simd_for(m.n, [&](std::int32_t p) {
            vxs_w[p] = vx[p];
            vzs_w[p] = vz[p];
            vx[p] = (vx[p] + h * fx[p] * inv_m) * damp;
            vz[p] = (vz[p] + h * fz[p] * inv_m) * damp;
            response[p] = damp;
        });
    } else {
        parallel_simd_for(m.n, [&](std::int32_t p) {
            vxs_w[p] = vx[p];
            vzs_w[p] = vz[p];
            vx[p] = vx[p] + h * (fx[p] - nu * vx[p]) * inv_m;
            vz[p] = vz[p] + h * (fz[p] - nu * vz[p]) * inv_m;
            response[p] = damp;
        });
    }
    // Plates: x velocity prescribed, z from the plate's acceleration; rigid to friction.
    auto plate_kick = [&](const std::vector<std::int32_t>& plate, double a) {
        for (std::int32_t p : plate) {
            const auto q = static_cast<std::size_t>(p);
            vx[q] = vxs_w[q];
            vz[q] = vzs_w[q] + h * a;
            response[q] = 0.0;
        }
    };
    plate_kick(m.top_plate, a_top);
    plate_kick(m.bottom_plate, a_bottom);

    Ledger& L = s.ledger;
    // Friction (SPEC §3): only touching unbonded pairs, and only when mu > 0.
    if (friction_->method() != FrictionMethod::none && m.mu > 0.0 && !ws_.contacts.empty()) {
        HalfStep hs;
        hs.h = h;
        hs.vx_start = ws_.vx_start.data();
        hs.vz_start = ws_.vz_start.data();
        hs.vx_free = vx;
        hs.vz_free = vz;
        hs.response = response;
        const auto t0 = std::chrono::steady_clock::now();
        friction_->solve(m, ws_.contacts, hs, s.pairs, s.friction, friction_out_);
        ws_.friction_seconds +=
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        s.friction.solves += 1;
        s.friction.pair_solves += static_cast<std::int64_t>(ws_.contacts.size());
        s.friction.largest_system = std::max<std::int64_t>(
            s.friction.largest_system, static_cast<std::int64_t>(ws_.contacts.size()));
        // Apply every pair's friction first: a particle in several pairs ends the half step
        // with the sum, and each pair's heat needs those final velocities.
        for (std::size_t k = 0; k < ws_.contacts.size(); ++k) {
            const Contact& c = ws_.contacts[k];
            const double f = friction_out_.f[k];
            vx[c.i] += h * response[c.i] * f * c.tx;
            vz[c.i] += h * response[c.i] * f * c.tz;
            vx[c.j] -= h * response[c.j] * f * c.tx;
            vz[c.j] -= h * response[c.j] * f * c.tz;
        }
        for (std::size_t k = 0; k < ws_.contacts.size(); ++k) {
            const Contact& c = ws_.contacts[k];
            const double f = friction_out_.f[k];
            const double w0 = (ws_.vx_start[static_cast<std::size_t>(c.i)] -
                               ws_.vx_start[static_cast<std::size_t>(c.j)]) *
                                  c.tx +
                              (ws_.vz_start[static_cast<std::size_t>(c.i)] -
                               ws_.vz_start[static_cast<std::size_t>(c.j)]) *
                                  c.tz;
            const double w1 = (vx[c.i] - vx[c.j]) * c.tx + (vz[c.i] - vz[c.j]) * c.tz;
            // Eq. 76 in mid-point form; for a bouncing pair the true friction before and after
            // the reversal instant tau (SPEC §6): a_d against |w| on both sides.
            const double tau = friction_out_.tau_reverse[k];
            const double heat =
                std::isfinite(tau)
                    ? m.mass * c.a_dyn * 0.5 * (std::abs(w0) * tau + std::abs(w1) * (h - tau))
                    : -m.mass * f * h * 0.5 * (w0 + w1);
            L.E_h += heat;
            if (heat < 0.0) L.E_h_neg += heat;
            s.heat[static_cast<std::size_t>(c.i)] += 0.5 * heat;  // where the heat is made
            s.heat[static_cast<std::size_t>(c.j)] += 0.5 * heat;
            // A plate particle does not yield to friction (response 0): the drive absorbs the
            // pair force, and its work enters W_ext.
            auto absorb = [&](std::int32_t p, double sign) {
                const auto q = static_cast<std::size_t>(p);
                if (response[q] != 0.0) return;
                const double fx_drive = -sign * m.mass * f * c.tx;
                const double fz_drive = -sign * m.mass * f * c.tz;
                L.W_H += h * fx_drive * 0.5 * (ws_.vx_start[q] + vx[q]);
                (m.kind[q] == ParticleKind::top_plate ? L.W_top : L.W_bottom) +=
                    h * fz_drive * 0.5 * (ws_.vz_start[q] + vz[q]);
            };
            absorb(c.i, +1.0);
            absorb(c.j, -1.0);
        }
    }

    // Viscous work (Eqs. 72-73): F_v(t) = -nu v(t), v(t) = v_end (first half) or v_start.
    // An inviscid scene skips it: every term would be +-0, their sum +0, and E_v + 0 == E_v.
    const double* vxs = ws_.vx_start.data();
    const double* vzs = ws_.vz_start.data();
    if (nu != 0.0) {
        double* e = ws_.scratch.data();
        const double* vtx = first ? vx : vxs;
        const double* vtz = first ? vz : vzs;
        // nu * h * (...) is (nu * h) * (...): nuh gives the same bits.
        const double nuh = nu * h;
        parallel_simd_for(m.n, [=](std::int32_t p) {
            e[p] = nuh * (vtx[p] * 0.5 * (vxs[p] + vx[p]) + vtz[p] * 0.5 * (vzs[p] + vz[p]));
        });
        // Plates are driven, not damped (their velocity is prescribed or load-controlled).
        for (const auto* plate : {&m.top_plate, &m.bottom_plate})
            for (std::int32_t p : *plate) e[static_cast<std::size_t>(p)] = 0.0;
        L.E_v += deterministic_sum(ws_, m.n, e);
    }

    // Plate work (Eqs. 79-80): the drive supplies M a_plate - F_i on each plate particle (it
    // cancels the horizontal force to hold +-V and leaves the load-controlled vertical motion).
    auto plate_work = [&](const std::vector<std::int32_t>& plate, double a, double& W_normal) {
        double wh = 0.0, wn = 0.0;
        for (std::int32_t p : plate) {
            const auto q = static_cast<std::size_t>(p);
            wh += -ws_.fx[q] * 0.5 * (vxs[q] + vx[q]);
            wn += (m.mass * a - ws_.fz[q]) * 0.5 * (vzs[q] + vz[q]);
        }
        L.W_H += h * wh;
        W_normal += h * wn;
    };
    plate_work(m.top_plate, a_top, L.W_top);
    plate_work(m.bottom_plate, a_bottom, L.W_bottom);
}

// Eq. 2: a bond whose length at t exceeds its r_break breaks forever, exactly at t. Its
// stored energy 1/2 k (r - r0)^2 leaves E_p and is booked as fracture energy (Eq. 70).
void Simulation::break_bonds() {
    const Model& m = model_;
    State& s = state_;
    // Bond lengths at x(t) come from the force pass; only breakable bonds are tested.
    // The force pass counted bonds past their threshold: none, no test (the common step).
    if (ws_.bonds_over_rbreak == 0) return;
    const double* r = ws_.bond_r.data();
    bool any = false;
    for (std::int32_t b : m.breakable_bonds) {  // in bond order: deterministic E_f
        const auto q = static_cast<std::size_t>(b);
        if (s.bond_broken[q] || r[q] <= m.r_break_of_class[m.bonds[q].break_class]) continue;
        s.bond_broken[q] = 1;
        ws_.bond_on[q] = 0.0;
        ws_.bond_rbreak[q] = std::numeric_limits<double>::infinity();
        s.ledger.E_f += BondLaw{m.k, m.r0}.energy(r[q]);
        s.ledger.bonds_broken += 1;
        any = true;
    }
    if (!any) return;
    ws_.surface_dirty = true;  // new faces: the contact search must look at them next step
    compute_forces();          // F_I(t+)
}

void Simulation::observe(double dt) {
    const Model& m = model_;
    const State& s = state_;
    Ledger& L = state_.ledger;
    double* e = ws_.scratch.data();
    double vmax2 = 0.0;
    // Free particles' |v|^2 max: the others enter as 0 (v2 >= 0), so the loop is branch-free.
    const double* vx = s.vx.data();
    const double* vz = s.vz.data();
    const ParticleKind* kind = m.kind.data();
    const double half_m = 0.5 * m.mass;
    auto body = [&](std::int32_t p, double& vm) {
        const double v2 = vx[p] * vx[p] + vz[p] * vz[p];
        e[p] = half_m * v2;
        vm = std::max(vm, kind[p] == ParticleKind::free ? v2 : 0.0);
    };
    if (m.n >= kParallelMinItems) {
#pragma omp parallel for simd schedule(static) reduction(max : vmax2)
        for (std::int32_t p = 0; p < m.n; ++p) body(p, vmax2);
    } else {
#pragma omp simd reduction(max : vmax2)
        for (std::int32_t p = 0; p < m.n; ++p) body(p, vmax2);
    }
    obs_.time = s.time;
    obs_.dt = dt;
    obs_.E_ke = deterministic_sum(ws_, m.n, e);
    obs_.E_p = E_p_;
    obs_.vmax = std::sqrt(vmax2);
    obs_.contacts = static_cast<std::int32_t>(ws_.contacts.size());

    const double W = L.W_ext();
    L.max_abs_W = std::max(L.max_abs_W, std::abs(W));
    const double imbalance = obs_.E_ke + obs_.E_p + L.E_f + L.E_v + L.E_h - W - L.E0;
    const double scale = std::max(std::abs(L.E0), L.max_abs_W);
    obs_.energy_error = scale > 0.0 ? std::abs(imbalance) / scale : std::abs(imbalance);
    check_finite();
    L.max_abs_imbalance = std::max(L.max_abs_imbalance, std::abs(imbalance));

    // Eq. 95 from the mean block force on one particle of each plate row (Eq. 83).
    obs_.loaded = false;
    obs_.mu_f = 0.0;
    obs_.plate_normal = obs_.plate_shear = 0.0;
    if (!m.top_plate.empty() && !m.bottom_plate.empty()) {
        const PlateForces pf = plate_forces();
        const double f1x = pf.x1, f1z = pf.z1, f2x = pf.x2, f2z = pf.z2;
        obs_.plate_normal = 0.5 * (f1z - f2z);
        obs_.plate_shear = -0.5 * (f1x - f2x);
        obs_.top_z = s.z[static_cast<std::size_t>(m.top_plate.front())];
        obs_.bottom_z = s.z[static_cast<std::size_t>(m.bottom_plate.front())];
        // The plates push the blocks; mu_f means something once the load is established.
        obs_.loaded = normal_load_reached(m, obs_.plate_normal);
        if (f1z - f2z != 0.0) obs_.mu_f = -(f1x - f2x) / (f1z - f2z);
        if (obs_.loaded) {  // time-weighted statistics of mu_f (rectangle rule, weight dt)
            L.mu_f_weight += dt;
            L.mu_f_sum += dt * obs_.mu_f;
            L.mu_f_sq_sum += dt * obs_.mu_f * obs_.mu_f;
            L.mu_f_min = std::min(L.mu_f_min, obs_.mu_f);
            L.mu_f_max = std::max(L.mu_f_max, obs_.mu_f);
        }
    }
}

// E_th = integral of mu N v_rel dt, N = n_x * (mean normal force per plate particle),
// v_rel = 2V (SPEC §4; Eq. 96 in words), booked per half step with N from the current forces.
void Simulation::book_theoretical_heat(double h) {
    const Model& m = model_;
    if (m.top_plate.empty() || m.bottom_plate.empty()) return;
    const PlateForces pf = plate_forces();
    const double normal = 0.5 * (pf.z1 - pf.z2);
    state_.ledger.E_th +=
        m.mu * static_cast<double>(m.top_plate.size()) * normal * 2.0 * m.plate_speed * h;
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
}

// Fault slip for the event catalogue: the drift's mean x-displacement of the upper face minus
// the lower face (exactly what drift() moved them, summed in ascending particle order).
void Simulation::book_fault_slip(double dt) {
    const Model& m = model_;
    if (m.lower_face.empty() || m.upper_face.empty()) return;
    double upper = 0.0, lower = 0.0;
    for (std::int32_t p : m.upper_face) upper += state_.vx[static_cast<std::size_t>(p)];
    for (std::int32_t p : m.lower_face) lower += state_.vx[static_cast<std::size_t>(p)];
    state_.ledger.fault_slip += dt * (upper / static_cast<double>(m.upper_face.size()) -
                                      lower / static_cast<double>(m.lower_face.size()));
}

// Blow-up detection after every step: NaN/Inf, runaway energy, particles faster than any
// wave the lattice carries. The State is left as it is (not checkpointed by the runner).
void Simulation::check_finite() const {
    const LimitParams& lim = model_.params.limits;
    std::ostringstream msg;
    msg << "numerical failure at step " << state_.step + 1 << ", t = " << state_.time << ": ";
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
    else
        return;
    throw NumericalFailure(msg.str());
}

}  // namespace lsm
