// The energy ledger's bookings (docs/MODEL.md, "Energy ledger"): every term of E_ke + E_p + E_f +
// E_v + E_h - W_ext = E0 that the step moves, in one place. Friction heat (Eq. 76), viscous work
// (Eqs. 72-73) and plate work (Eqs. 79-80) per half kick; the theoretical heat (Eq. 96) per half
// step; fault slip per drift; the observables and the energy error once per step; E0 before the
// first. Fracture energy (Eq. 70) is booked where bonds break (stepper.cpp).
#include <algorithm>
#include <cmath>

#include "lsm/forces.hpp"
#include "lsm/stepper.hpp"

namespace lsm {

// E0: the initial mechanical energy, kinetic plus the potential of the current positions
// (booked before the first step).
void Simulation::book_initial_energy() {
    for (std::int32_t p = 0; p < model_.n; ++p) {
        const auto q = static_cast<std::size_t>(p);
        ws_.scratch[q] =
            0.5 * model_.mass * (state_.vx[q] * state_.vx[q] + state_.vz[q] * state_.vz[q]);
    }
    state_.ledger.E0 = deterministic_sum(ws_, model_.n, ws_.scratch.data()) + E_p_;
    if (model_.compliant_machine()) state_.ledger.E0 += spring_energy();
}

// Heat of each touching pair over the half step (Eq. 76 in mid-point form), where it is made
// (half to each particle), and what a plate particle absorbs instead of yielding.
void Simulation::book_friction_heat(double h) {
    const Model& m = model_;
    State& s = state_;
    Ledger& L = s.ledger;
    const double* vx = s.vx.data();
    const double* vz = s.vz.data();
    const double* response = response_;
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
        // the reversal instant tau (docs/MODEL.md, "Energy ledger"): a_d against |w| on both sides.
        const double tau = friction_out_.tau_reverse[k];
        const double heat = std::isfinite(tau) ? m.mass * c.a_dyn * 0.5 *
                                                     (std::abs(w0) * tau + std::abs(w1) * (h - tau))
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

// nu h of the viscous work's terms (nu * h * (...) is (nu * h) * (...): nuh gives the same bits).
double Simulation::viscous_nuh(double h) const {
    return model_.viscosity() * h;
}

// Viscous work (Eqs. 72-73): F_v = -nu v at the instant the half kick takes it, v_end
// (implicit) or v_start; plates are driven, not damped, and enter as 0 (viscous_term(),
// stepper.hpp). The sum is deterministic_sum_of's over the particles, in its fixed blocks: the
// half kick's loop summed each block at its frictionless end velocities (free_kick), so only
// the blocks with a particle friction moved are summed again here. An inviscid scene skips it:
// every term would be +-0, their sum +0, and E_v + 0 == E_v.
void Simulation::book_viscous_work(double h, Viscosity viscosity) {
    const Model& m = model_;
    if (m.viscosity() == 0.0) return;
    const double* vx = state_.vx.data();
    const double* vz = state_.vz.data();
    const double* vxs = ws_.vx_start.data();
    const double* vzs = ws_.vz_start.data();
    const double* is_free = ws_.is_free.data();
    const bool implicit = viscosity == Viscosity::implicit;
    const double nuh = viscous_nuh(h);
    const auto term = [=](std::int32_t p) {
        return viscous_term(nuh, implicit, vxs[p], vzs[p], vx[p], vz[p], is_free[p]);
    };
    const auto none = [](std::int32_t) { return 0.0; };
    double* partial = ws_.viscous_partial.data();
    const auto nblocks = static_cast<std::int32_t>(ws_.viscous_partial.size());
    double sum = 0.0;
    for (std::int32_t b = 0; b < nblocks; ++b) {
        if (ws_.viscous_stale[static_cast<std::size_t>(b)]) {
            detail::sum_block<false>(b, m.n, term, none, partial, nullptr);
            ws_.viscous_stale[static_cast<std::size_t>(b)] = 0;
        }
        sum += partial[b];
    }
    state_.ledger.E_v += sum;
}

// Plate work (Eqs. 79-80): the drive supplies M a_plate - F_i on each plate particle (it
// cancels the horizontal force to hold +-V and leaves the load-controlled vertical motion).
// With a machine spring nothing holds the top plate in x (the block's force and the spring's
// move it, and the spring's energy is potential): the drive's work there is the load point's,
// the spring force K e on each particle times the load point's speed (docs/MODEL.md,
// "Machine stiffness").
void Simulation::book_plate_work(double h, const PlateAccel& a) {
    const Model& m = model_;
    Ledger& L = state_.ledger;
    const double* vx = state_.vx.data();
    const double* vz = state_.vz.data();
    const double* vxs = ws_.vx_start.data();
    const double* vzs = ws_.vz_start.data();
    auto plate_work = [&](const std::vector<std::int32_t>& plate, double az, bool spring,
                          double& W_normal) {
        double wh = 0.0, wn = 0.0;
        for (std::int32_t p : plate) {
            const auto q = static_cast<std::size_t>(p);
            wh += spring ? a.spring * a.load_speed : -ws_.fx[q] * 0.5 * (vxs[q] + vx[q]);
            wn += (m.mass * az - ws_.fz[q]) * 0.5 * (vzs[q] + vz[q]);
        }
        L.W_H += h * wh;
        W_normal += h * wn;
    };
    plate_work(m.top_plate, a.top, m.compliant_machine(), L.W_top);
    plate_work(m.bottom_plate, a.bottom, false, L.W_bottom);
}

// E_th = integral of mu N v_rel dt, N = n_x * (mean normal force per plate particle),
// v_rel = 2|V| (docs/MODEL.md, "Observables"; Eq. 96 in words; |V| of the step under way with a
// loading schedule), booked per half step with N from the current forces.
void Simulation::book_theoretical_heat(double h) {
    const Model& m = model_;
    if (m.top_plate.empty() || m.bottom_plate.empty()) return;
    const PlateForces pf = plate_forces();
    const double normal = 0.5 * (pf.z1 - pf.z2);
    state_.ledger.E_th +=
        m.mu() * static_cast<double>(m.top_plate.size()) * normal * 2.0 * drive_speed_ * h;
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

// The observables at t + dt and the ledger's running figures: E_ke, E_p and the energy error
// (docs/MODEL.md, "Energy ledger"), the limits checked (blow-up), mu_f (Eq. 95) and its loaded-time
// statistics.
void Simulation::observe_and_book(double dt) {
    const Model& m = model_;
    const State& s = state_;
    Ledger& L = state_.ledger;
    // E_ke and, over the free particles (the others enter as 0, v2 >= 0), the largest |v|^2, in
    // one pass over the velocities: each block's sum and maximum in lanes (vectorised). The
    // plates' 0 is |v|^2 times the 1.0/0.0 mask, exact, where a select or a branch on the kinds
    // left the loop scalar (a NaN or infinite |v|^2 times 0 is NaN, which the max passes over as
    // it passes over a free particle's NaN: E_ke is then NaN, and check_limits() stops the run).
    // The sum is deterministic_sum's; max is exact in any order, so the lanes change no bit.
    const double* vx = s.vx.data();
    const double* vz = s.vz.data();
    const double* is_free = ws_.is_free.data();  // 1 for free particles, 0 for plates
    const double half_m = 0.5 * m.mass;
    const SumAndMax ke = deterministic_sum_and_max_of(
        ws_, m.n, [=](std::int32_t p) { return half_m * (vx[p] * vx[p] + vz[p] * vz[p]); },
        [=](std::int32_t p) { return (vx[p] * vx[p] + vz[p] * vz[p]) * is_free[p]; });
    const double vmax2 = ke.max;
    obs_.time = s.time;
    obs_.dt = dt;
    obs_.E_ke = ke.sum;
    obs_.E_p = E_p_;                                         // Eq. 69
    if (m.compliant_machine()) obs_.E_p += spring_energy();  // and the spring's 1/2 K e^2
    obs_.vmax = std::sqrt(vmax2);
    obs_.contacts = static_cast<std::int32_t>(ws_.contacts.size());

    const double W = L.W_ext();
    L.max_abs_W = std::max(L.max_abs_W, std::abs(W));
    const double imbalance = obs_.E_ke + obs_.E_p + L.E_f + L.E_v + L.E_h - W - L.E0;
    const double scale = std::max(std::abs(L.E0), L.max_abs_W);
    obs_.energy_error = scale > 0.0 ? std::abs(imbalance) / scale : std::abs(imbalance);
    check_limits();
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
        // Measured in the sense the plates drive (LoadAt::direction: -1 under reversed
        // shear, so that mu_f stays the friction resisting the sliding; exactly 1 otherwise).
        const double sense =
            m.params.loading.schedule.empty() ? 1.0 : load_at(m.params.loading, s.time).direction;
        obs_.plate_shear *= sense;
        if (f1z - f2z != 0.0) obs_.mu_f = -(f1x - f2x) / (f1z - f2z) * sense;
        if (obs_.loaded) {  // time-weighted statistics of mu_f (rectangle rule, weight dt)
            L.mu_f_weight += dt;
            L.mu_f_sum += dt * obs_.mu_f;
            L.mu_f_sq_sum += dt * obs_.mu_f * obs_.mu_f;
            L.mu_f_min = std::min(L.mu_f_min, obs_.mu_f);
            L.mu_f_max = std::max(L.mu_f_max, obs_.mu_f);
        }
    }
}

}  // namespace lsm
