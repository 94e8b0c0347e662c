// Laws pinned to what theory gives, in scenes small enough to know the answer exactly: the
// adaptive rule (Eqs. 98-100) inside its range, Cundall's spring over one half step (Eqs.
// 32-37), mu_f as plate shear over the instantaneous plate normal force (Eq. 95), Eq. 92, the
// heat of a steadily sheared contact against mu N v (Eqs. 75-77, 96), and the unbonded
// repulsion's cutoff (Eq. 6 with R = r0). Values are chosen as dyadic fractions wherever the
// law is a few products and sums, so that the expected numbers are exact in binary and the
// tests compare bits; each other tolerance says where it comes from.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include "lsm/contacts.hpp"
#include "lsm/forces.hpp"
#include "lsm/friction.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

constexpr double kU = std::numeric_limits<double>::epsilon() / 2;  // unit round-off 2^-53

// ---- adaptive time step ----------------------------------------------------------------

// One free particle, no bonds, no viscosity, no plates: it coasts at exactly the velocity it
// is given, so |v|max (Eq. 98) is whatever the test sets. Rule parameters are dyadic, so
// every value of Eq. 99 below is exact in binary and independent of evaluation order.
Params coasting_params() {
    Params p;
    p.material.viscosity = 0.0;
    p.material.mu = 0.0;
    p.time.policy = DtPolicy::adaptive;
    p.time.dt = 0.25;  // the first step
    AdaptiveParams& a = p.time.adaptive;
    a.dt0 = 0.25;
    a.dt_min = 0.0625;
    a.dt_max = 0.75;
    a.K = std::ldexp(1.0, -12);
    a.K_prime = std::ldexp(1.0, -8);
    a.gamma1 = 0.25;
    a.gamma2 = 0.75;
    return p;
}

// Sets the particle's speed (along x) for the next step; E0 follows so the energy check holds.
void set_speed(Simulation& sim, double v) {
    State s = sim.state();
    s.vx[0] = v;
    s.vz[0] = 0.0;
    s.ledger.E0 = 0.5 * v * v;
    s.ledger.max_abs_imbalance = 0.0;
    sim.set_state(s);
}

}  // namespace

// Eq. 99 with memory (Eq. 100): dt_g = dt0 (1 - g) K'/|v| + g dt_g(previous), g = gamma1
// while |v|max grows (or holds), gamma2 while it falls; the step is clamp(dt_g, dt_min,
// dt_max) for |v| > K (Eq. 98), dt_max for |v| <= K; a step whose end asks for less than it
// used is redone with half the step (paper, "adaptive time step"). Exact values, both
// branches, inside (dt_min, dt_max).
TEST(AdaptiveRule, Eqs98To100InsideTheRangeExactly) {
    const Params p = coasting_params();
    Simulation sim(build_custom(p, 0.0, {0.0}, {0.0}, {ParticleKind::free}, {}, {0}));
    const double K_prime = p.time.adaptive.K_prime;

    // Step 1: |v| = K'/2 grows from 0: gamma1. No memory yet, so the previous dt_g is the step
    // used (0.25): 0.25 * 0.75 * 2 + 0.25 * 0.25 = 0.4375.
    set_speed(sim, K_prime / 2);
    sim.step();
    EXPECT_EQ(sim.observables().vmax, K_prime / 2);
    EXPECT_EQ(sim.state().dt.next, 0.4375);
    EXPECT_EQ(sim.state().dt.gamma_memory, 0.4375);
    EXPECT_EQ(sim.state().dt.vmax_prev, K_prime / 2);
    EXPECT_EQ(sim.state().time, 0.25);

    // Step 2: |v| = K'/4 falls: gamma2. 0.25 * 0.25 * 4 + 0.75 * 0.4375 = 0.578125 (gamma1
    // here would give 0.859375, clamped to 0.75). Longer than the step used: not redone.
    set_speed(sim, K_prime / 4);
    sim.step();
    EXPECT_EQ(sim.state().dt.next, 0.578125);
    EXPECT_EQ(sim.state().dt.gamma_memory, 0.578125);
    EXPECT_EQ(sim.state().time, 0.25 + 0.4375);
    EXPECT_EQ(sim.state().dt.redone, 0);

    // Step 3: |v| = K'/2 grows again: gamma1, 0.375 + 0.25 * 0.578125 = 0.51953125, shorter
    // than the 0.578125 used: the step is redone from its start with 0.2890625 (>= dt_min);
    // the redo sees the same |v| and the memory of before the step, so it asks 0.51953125
    // again, which is longer than 0.2890625: accepted.
    set_speed(sim, K_prime / 2);
    sim.step();
    EXPECT_EQ(sim.state().dt.redone, 1);
    EXPECT_EQ(sim.state().time, 0.25 + 0.4375 + 0.2890625);
    EXPECT_EQ(sim.state().dt.next, 0.51953125);
    EXPECT_EQ(sim.state().dt.gamma_memory, 0.51953125);
    // Only the halved step moved the particle in step 3 (the undone one left no trace).
    EXPECT_EQ(sim.state().x[0],
              0.25 * K_prime / 2 + 0.4375 * K_prime / 4 + 0.2890625 * K_prime / 2);

    // Step 4: |v| = K/2 <= K falls: dt_max (Eq. 98), whatever dt_g; the memory keeps dt_g
    // capped at dt_max: 0.25 * 0.25 * 32 + 0.75 * 0.51953125 = 2.3896484375 -> 0.75.
    set_speed(sim, p.time.adaptive.K / 2);
    sim.step();
    EXPECT_EQ(sim.state().dt.next, p.time.adaptive.dt_max);
    EXPECT_EQ(sim.state().dt.gamma_memory, p.time.adaptive.dt_max);
    EXPECT_EQ(sim.state().dt.vmax_prev, p.time.adaptive.K / 2);
}

// The predictive rule (stepper.cpp, Simulation::predictive_dt) on the coasting particle, exact
// values (dyadic parameters): dt_max while quiet for less than stick_after, then dt_stick; a
// step whose end asks for less than redo_fraction of it redone with the step asked for
// (Eq. 99's value, not half), the undone step leaving no trace; a growing |v|max shortens the
// next step to rise_factor times the root of dt g^(dt / dt_used) = Eq. 99's step.
TEST(AdaptiveRule, PredictiveRuleStickRedoAndTrend) {
    Params p = coasting_params();
    AdaptiveParams& a = p.time.adaptive;
    a.rule = DtRule::predictive;
    a.dt_min = 0.015625;
    a.dt_stick = 0.8125;
    a.stick_after = 0.5;
    a.redo_fraction = 0.5;
    a.rise_factor = 0.5;
    Simulation sim(build_custom(p, 0.0, {0.0}, {0.0}, {ParticleKind::free}, {}, {0}));
    // The predicted step before rise_factor must solve dt g^(dt / dt_used) = asked (Newton
    // converged: relative residual at round-off, 1e-12 leaves room for the four iterations).
    auto expect_root = [&](double next, double g, double dt_used, double asked) {
        const double dt = next / a.rise_factor;
        EXPECT_NEAR(dt * std::pow(g, dt / dt_used) / asked, 1.0, 1e-12);
        EXPECT_LT(next, a.rise_factor * asked);  // shorter than the paper's next step
    };

    // Quiet (|v| = K/2 <= K, nothing slides): 0.25 of quiet time < 0.5: dt_max.
    set_speed(sim, a.K / 2);
    sim.step();
    EXPECT_EQ(sim.state().dt.quiet_time, 0.25);
    EXPECT_EQ(sim.state().dt.next, a.dt_max);
    // 1.0 of quiet time >= 0.5: dt_stick.
    sim.step();
    EXPECT_EQ(sim.state().dt.quiet_time, 1.0);
    EXPECT_EQ(sim.state().dt.next, a.dt_stick);
    EXPECT_EQ(sim.state().dt.gamma_memory, a.dt_max);  // Eq. 99's memory, capped as before

    // |v| jumps to 4 K' (grows: gamma1): Eq. 99 asks 0.25 * 0.75 / 4 + 0.25 * 0.75 = 0.234375
    // < 0.5 * 0.8125: redone once, with 0.234375 (the paper's rule would halve to 0.40625).
    // The redo asks 0.234375 again (same |v|, memory of before the step): accepted.
    const double x0 = sim.state().x[0];
    set_speed(sim, 4 * a.K_prime);
    sim.step();
    EXPECT_EQ(sim.state().dt.redone, 1);
    EXPECT_EQ(sim.state().time, 0.25 + 0.75 + 0.234375);
    EXPECT_EQ(sim.state().x[0], x0 + 0.234375 * 4 * a.K_prime);  // only the redone step moved
    EXPECT_EQ(sim.state().dt.quiet_time, 0.0);                   // |v| > K: not quiet
    EXPECT_EQ(sim.state().dt.gamma_memory, 0.234375);
    // |v| grew 128-fold (from K/2) in 0.234375.
    expect_root(sim.state().dt.next, 128.0, 0.234375, 0.234375);

    // |v| constant (no growth): Eq. 99's step 0.25 * 0.75 / 4 + 0.25 * 0.234375 = 0.10546875
    // as it is, not redone.
    sim.step();
    EXPECT_EQ(sim.state().dt.redone, 1);
    EXPECT_EQ(sim.state().dt.next, 0.10546875);

    // |v| doubles to 8 K': Eq. 99 asks 0.25 * 0.75 / 8 + 0.25 * 0.10546875 = 0.0498046875
    // < 0.5 * 0.10546875: redone with it; then the trend: 2-fold in 0.0498046875.
    const double t0 = sim.state().time;
    set_speed(sim, 8 * a.K_prime);
    sim.step();
    EXPECT_EQ(sim.state().dt.redone, 2);
    EXPECT_EQ(sim.state().time, t0 + 0.0498046875);
    EXPECT_EQ(sim.state().dt.gamma_memory, 0.0498046875);
    expect_root(sim.state().dt.next, 2.0, 0.0498046875, 0.0498046875);
}

// ---- Cundall's spring over one half step ---------------------------------------------------

namespace {

// A free particle 1 pressed on an immovable particle 0 (a plate particle: infinite mass to
// friction), 2^-7 r0 apart from touching: e_r = (0, -1), t = (1, 0), so the slip is
// w = (v_0 - v_1) . t = -v_1x. mu = 0.5: a_d = mu k/M (r0 - r)/r0 = 2^-8 exactly (Eq. 10).
struct PressedPair {
    Model m;
    State s;
    Workspace ws;
    std::unique_ptr<FrictionSolver> solver;
    PressedPair(FrictionMethod method, double ks) {
        Params p;
        p.material.mu = 0.5;
        p.material.viscosity = 0.0;
        p.friction.method = method;
        p.friction.cundall.ks = ks;
        Scene sc = build_custom(p, 0.0, {0.0, 0.0}, {0.0, 1.0 - std::ldexp(1.0, -7)},
                                {ParticleKind::bottom_plate, ParticleKind::free}, {}, {1, 1});
        m = std::move(sc.model);
        s = std::move(sc.state);
        solver = make_friction_solver(m);
        update_contacts(m, s, ws);
        FrictionPairs scratch;
        align_pair_memory(ws.contacts, s.pairs, scratch);
    }
    // One half step of length h from slip w0 (the particle's free velocity equals its start
    // velocity: no other force). Returns f.
    double half_step(double h, double w0) {
        const std::vector<double> vx = {0.0, -w0}, vz = {0.0, 0.0}, resp = {0.0, 1.0};
        HalfStep hs;
        hs.h = h;
        hs.vx_start = vx.data();
        hs.vz_start = vz.data();
        hs.vx_free = vx.data();
        hs.vz_free = vz.data();
        hs.response = resp.data();
        FrictionOutput out;
        solver->solve(m, ws.contacts, hs, s.pairs, s.friction, out);
        return out.f.at(0);
    }
};

}  // namespace

// Eqs. 32-37: the shear force F_s = F_s(previous) - K_s h w(start) (incremental spring over
// the half step h), applied as a = F_s / M while |a| <= a_d; beyond, a = sign(F_s) a_d and
// the stored force is capped at M a_d. K_s = 2, h = 2^-3, w0 = 2^-6: K_s h w0 = 2^-8.
TEST(CundallSpring, OneHalfStepExactly) {
    PressedPair P(FrictionMethod::cundall, 2.0);
    ASSERT_EQ(P.ws.contacts.size(), 1u);
    const Contact& c = P.ws.contacts[0];
    ASSERT_EQ(c.a_dyn, std::ldexp(1.0, -8));
    ASSERT_EQ(c.tx, 1.0);
    ASSERT_EQ(c.tz, 0.0);
    const double h = 0.125, w0 = std::ldexp(1.0, -6);
    // A new contact: no stored force: f = -K_s h w0 = -2^-8 = -a_d, on the cap, not beyond.
    EXPECT_EQ(P.half_step(h, w0), -std::ldexp(1.0, -8));
    EXPECT_EQ(P.s.pairs.shear[0], -std::ldexp(1.0, -8));
    EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::static_);
    // Stored 2^-9 (set by hand): f = 2^-9 - 2^-8 = -2^-9, inside the cap: static.
    P.s.pairs.shear[0] = std::ldexp(1.0, -9);
    EXPECT_EQ(P.half_step(h, w0), -std::ldexp(1.0, -9));
    EXPECT_EQ(P.s.pairs.shear[0], -std::ldexp(1.0, -9));
    EXPECT_EQ(P.s.pairs.accel[0], -std::ldexp(1.0, -9));
    // The slip reversed: the spring unloads, f = -2^-9 + 2^-8 = +2^-9.
    EXPECT_EQ(P.half_step(h, -w0), std::ldexp(1.0, -9));
    // Stored -2^-8 and loaded further: -2^-7 exceeds a_d: sliding at -a_d, stored -M a_d.
    P.s.pairs.shear[0] = -std::ldexp(1.0, -8);
    EXPECT_EQ(P.half_step(h, w0), -std::ldexp(1.0, -8));
    EXPECT_EQ(P.s.pairs.shear[0], -std::ldexp(1.0, -8));
    EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::dynamic);
    EXPECT_EQ(P.s.friction.sliding_pairs, 1);
    EXPECT_EQ(P.s.friction.static_pairs, 3);
    // Just beyond the cap (by 2^-8 of it): sliding, held at a_d exactly; a test of |a| > a_d
    // with any slack would let this pair hold more than mu N.
    P.s.pairs.shear[0] = -std::ldexp(1.0, -16);
    EXPECT_EQ(P.half_step(h, w0), -std::ldexp(1.0, -8));
    EXPECT_EQ(P.s.pairs.shear[0], -std::ldexp(1.0, -8));
    EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::dynamic);
    // The half-step length enters linearly: h/2 loads half as much.
    P.s.pairs.shear[0] = 0.0;
    EXPECT_EQ(P.half_step(h / 2, w0), -std::ldexp(1.0, -9));
}

// The spring is carried from half step to half step by the stepper (friction memory follows
// its pair, Sec. "lsm" and Eq. 32): in the sheared stack below (see FrictionHeat), each
// contact slips at V while the free particle stays at rest, so after n half steps of length
// h each spring holds n K_s h V (opposing its slip), far below the cap mu N. The tilt of the
// contacts (theta = V t) changes the slips by O(theta^2): bound theta^2 (1.4e-10 here).
TEST(CundallSpring, TheStepperCarriesTheSpringAcrossSteps) {
    Params p;
    p.material.mu = 0.5;
    p.material.viscosity = 0.0;
    p.friction.method = FrictionMethod::cundall;
    p.friction.cundall.ks = 1.0;
    p.time.dt = 0.125;
    const double overlap = std::ldexp(1.0, -7);
    Scene sc = build_custom(
        p, 0.0, {0.0, 0.0, 0.0}, {0.0, 1.0 - overlap, 2 * (1.0 - overlap)},
        {ParticleKind::bottom_plate, ParticleKind::free, ParticleKind::top_plate}, {}, {1, 1, 1});
    const double V = std::ldexp(1.0, -20);
    sc.model.normal_force = overlap;
    sc.model.plate_speed = V;
    sc.state.vx = {-V, 0.0, V};
    Simulation sim(std::move(sc));
    const int steps = 100;
    for (int k = 0; k < steps; ++k) sim.step();
    const State& s = sim.state();
    ASSERT_EQ(s.pairs.shear.size(), 2u);
    const double expect = 2.0 * steps * p.friction.cundall.ks * (p.time.dt / 2) * V;
    ASSERT_LT(expect, 0.1 * p.material.mu * overlap);  // below the cap: a pure spring
    const double theta = V * s.time;
    std::printf("[measured] cundall springs after %d steps: %.3g, %.3g relative to n K_s h V\n",
                steps, s.pairs.shear[0] / expect - 1.0, s.pairs.shear[1] / expect - 1.0);
    for (double f : s.pairs.shear) EXPECT_NEAR(f / expect, 1.0, theta * theta);
    // Both contacts' frames point down (e_r from the upper particle to the lower), both slip
    // at -V: the same spring, and their pulls on the free particle cancel.
    EXPECT_EQ(s.pairs.shear[0], s.pairs.shear[1]);
    EXPECT_EQ(s.friction.sliding_pairs, 0);
}

// ---- the iterative method on one pair (Eqs. 27-31) ----------------------------------------

// One pair alone: the acceleration that stops the slip by the end of the half step,
// f_s = -w_free / G_pp with G_pp = h (one movable particle), if |f_s| <= a_d (static); else the
// dynamic value opposing the start slip, -sign(w0) a_d (Eq. 31). h = 2^-3, a_d = 2^-8.
TEST(IterativeFriction, OnePairStaticOrDynamicExactly) {
    PressedPair P(FrictionMethod::iterative, 1.0);
    const double h = 0.125;
    // w0 = 2^-12: f_s = -2^-9, inside the cap.
    EXPECT_EQ(P.half_step(h, std::ldexp(1.0, -12)), -std::ldexp(1.0, -9));
    EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::static_);
    // w0 = 2^-10: f_s = -2^-7, twice the cap: dynamic at -a_d.
    EXPECT_EQ(P.half_step(h, std::ldexp(1.0, -10)), -std::ldexp(1.0, -8));
    EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::dynamic);
    // Just beyond the cap (f_s = -(1 + 2^-8) a_d): dynamic, at a_d exactly.
    EXPECT_EQ(P.half_step(h, std::ldexp(1.0, -11) + std::ldexp(1.0, -19)), -std::ldexp(1.0, -8));
    // Negative slip: the signs follow.
    EXPECT_EQ(P.half_step(h, -std::ldexp(1.0, -10)), std::ldexp(1.0, -8));
    EXPECT_EQ(P.s.friction.unconverged, 0);
}

// ---- lsm pair states (Eq. 64) -------------------------------------------------------------

// lsm on one pair at rest under a tangential load a (the frictionless end slip h a): static
// with f = -a while |a| < a_d, however close to the cap ("static" is |f| < a_d); beyond the
// cap, f = -a_d and the pair, at rest at the start, is "starting" (Eq. 64's states).
TEST(LsmFriction, OnePairStatesAtTheCap) {
    PressedPair P(FrictionMethod::lsm, 1.0);
    const double h = 0.125, ad = std::ldexp(1.0, -8);
    auto loaded = [&](double a) {  // one half step from rest with load a along the tangent
        const std::vector<double> vs = {0.0, 0.0}, vf = {0.0, -h * a}, vz = {0.0, 0.0},
                                  resp = {0.0, 1.0};
        HalfStep hs;
        hs.h = h;
        hs.vx_start = vs.data();
        hs.vz_start = vz.data();
        hs.vx_free = vf.data();
        hs.vz_free = vz.data();
        hs.response = resp.data();
        FrictionOutput out;
        P.solver->solve(P.m, P.ws.contacts, hs, P.s.pairs, P.s.friction, out);
        return out.f.at(0);
    };
    for (double frac : {0.5, 0.995, 1.0 - std::ldexp(1.0, -10)}) {
        // w_free = h a: f = -a holds it, up to the solve's regularisation (the Newton matrix
        // is shifted by 1e-12 of its largest entry: f is -a (1 - 1e-12)): 2e-12 relative.
        EXPECT_NEAR(loaded(frac * ad) / (-frac * ad), 1.0, 2e-12) << frac;
        EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::static_) << frac;
    }
    for (double frac : {1.0 + std::ldexp(1.0, -10), 1.005, 2.0}) {
        EXPECT_EQ(loaded(frac * ad), -ad) << frac;
        EXPECT_EQ(static_cast<PairState>(P.s.pairs.state[0]), PairState::starting) << frac;
    }
    EXPECT_EQ(P.s.friction.static_pairs, 3);
    EXPECT_EQ(P.s.friction.sliding_pairs, 3);
    EXPECT_EQ(P.s.friction.unconverged, 0);
}

// ---- plate speed -------------------------------------------------------------------------

// The plates move at +-V with V = plate_speed_vp x the model P-wave speed sqrt(9/8) (docs/MODEL.md,
// "Units and interactions", Fig. 6): one rounding of the product and sqrt(9/8)'s own, within 2 u.
TEST(Plates, SpeedIsAFractionOfTheModelPWaveSpeed) {
    Params p;
    p.geometry.nx = 8;
    p.geometry.block_rows = 4;
    p.loading.plate_speed_vp = 0.00024;
    Simulation sim(build_two_blocks(p));
    const Model& m = sim.model();
    const long double V =
        static_cast<long double>(p.loading.plate_speed_vp) * std::sqrt(9.0L / 8.0L);
    EXPECT_LT(std::abs(static_cast<long double>(m.plate_speed) / V - 1.0L), 2 * kU);
    for (int k = 0; k < 10; ++k) sim.step();
    for (std::int32_t q : m.top_plate)
        EXPECT_EQ(sim.state().vx[static_cast<std::size_t>(q)], m.plate_speed);
    for (std::int32_t q : m.bottom_plate)
        EXPECT_EQ(sim.state().vx[static_cast<std::size_t>(q)], -m.plate_speed);
}

// ---- heat of each half step, bouncing pairs included ---------------------------------------

namespace {
// What acts on the free particle P over one half step: the contact frame with the immovable
// particle, its a_d, and P's acceleration from the elastic forces (constant over the half
// step: Table V), all at the positions the half step starts from.
struct HalfStepFrame {
    double tx = 0.0, tz = 0.0, a_d = 0.0, ax = 0.0, az = 0.0;
};
HalfStepFrame frame_at(const Simulation& sim, const State& s, std::int32_t P) {
    Workspace ws = sim.workspace();
    ws.surface_dirty = true;
    ws.candidates_valid = false;
    for (auto* v : {&ws.fx, &ws.fz}) v->assign(s.x.size(), 0.0);
    update_contacts(sim.model(), s, ws);
    compute_elastic_forces(sim.model(), s, ws);
    HalfStepFrame f;
    for (const Contact& c : ws.contacts)
        if (c.j == P || c.i == P) {
            const double sgn = c.j == P ? -1.0 : 1.0;  // slip w = (v_i - v_j).t: P's sign
            f.tx = sgn * c.tx;
            f.tz = sgn * c.tz;
            f.a_d = c.a_dyn;
        }
    f.ax = ws.fx[static_cast<std::size_t>(P)] / sim.model().mass;
    f.az = ws.fz[static_cast<std::size_t>(P)] / sim.model().mass;
    return f;
}
}  // namespace

// A free particle P held down on an immovable particle A by two stretched bonds to immovable
// anchors beside A: a contact with a tangential spring. Displaced along the contact it
// oscillates, sliding against mu N, and at each turning point its slip reverses inside a half
// step (a bouncing pair). The heat of every half step is recomputed from outside the stepper:
// the slips at the half-step ends from the velocities (the middle one from the drift,
// (x(t + dt) - x(t)) / dt), f from the velocity change beyond the elastic kick, and the
// booking of docs/MODEL.md, "Energy ledger": M f h (w0 + w1)/2 against the slip for a pair that
// does not reverse (Eq. 76, mid-point form), and for a pair whose slip reversed and still slides at
// the end the true Coulomb work M a_d (|w0| tau + |w1| (h - tau)) / 2, with tau where the slip,
// falling at the constant rate g - sign(w0) a_d, passes zero. The sum equals E_h up to the
// rounding of the reconstructed slips, ulp(x) / (dt |v|) < 1e-12 relative here: bound 1e-10
// (measured 3e-15). (A slip that reverses late in a half step, where the end-of-half-step
// problem admits a static solution, is stopped by lsm rather than left sliding by the small
// (g - a_d)(h - tau) of true Coulomb: the method's end-of-step law, seen here once.)
TEST(FrictionHeat, EveryHalfStepBookedAsCoulombWorkBouncingIncluded) {
    Params p;
    p.material.mu = 0.05;
    p.material.viscosity = 0.0;
    p.friction.method = FrictionMethod::lsm;
    p.loading.plate_speed_vp = 0.0;  // A and the anchors at rest
    p.time.dt = 0.1;
    // Overlap 0.01 with A; bonds of length 1.00508 to anchors at +-0.1735 pull P down by about
    // the contact's repulsion.
    const double z1 = 0.99, d = 0.1735;
    Scene sc = build_custom(p, 0.0, {-d, 0.0, d, 0.1}, {0.0, 0.0, 0.0, z1},
                            {ParticleKind::bottom_plate, ParticleKind::bottom_plate,
                             ParticleKind::bottom_plate, ParticleKind::free},
                            {Bond{0, 3, 0}, Bond{2, 3, 0}}, {1, 1, 1, 1});
    const std::int32_t P = 3;
    Simulation sim(std::move(sc));
    const double M = sim.model().mass;
    double booked = 0.0;
    int bounces = 0;
    auto half = [&](const HalfStepFrame& f, double h, double vx0, double vz0, double vx1,
                    double vz1) {
        const double w0 = vx0 * f.tx + vz0 * f.tz;
        const double w1 = vx1 * f.tx + vz1 * f.tz;
        const double g = f.ax * f.tx + f.az * f.tz;  // slip rate from the elastic forces
        // P's velocity changed by h (a + f' t'), t' = -t along the slip: f from the rest.
        const double fr = ((vx1 - vx0) * f.tx + (vz1 - vz0) * f.tz) / h - g;
        // Reversed and still sliding at the end (a stopped pair is held to the solver's slip
        // tolerance, 1e-13): bouncing.
        if (f.a_d > 0.0 && w0 * w1 < 0.0 && std::abs(w1) > 1e-12) {
            const double slope = g - (w0 > 0 ? 1.0 : -1.0) * f.a_d;
            const double tau = -w0 / slope;
            ++bounces;
            booked += M * f.a_d * 0.5 * (std::abs(w0) * tau + std::abs(w1) * (h - tau));
        } else {
            booked += -M * fr * h * 0.5 * (w0 + w1);
        }
    };
    for (int k = 0; k < 600; ++k) {
        const State before = sim.state();
        const HalfStepFrame f0 = frame_at(sim, before, P);
        sim.step();
        const State& after = sim.state();
        const HalfStepFrame f1 = frame_at(sim, after, P);
        const auto q = static_cast<std::size_t>(P);
        const double vxm = (after.x[q] - before.x[q]) / p.time.dt;
        const double vzm = (after.z[q] - before.z[q]) / p.time.dt;
        half(f0, 0.5 * p.time.dt, before.vx[q], before.vz[q], vxm, vzm);
        half(f1, 0.5 * p.time.dt, vxm, vzm, after.vx[q], after.vz[q]);
        // P keeps touching A (the overlapping anchors' pairs are immovable: no friction, no heat).
        ASSERT_NE(std::find(after.pairs.key.begin(), after.pairs.key.end(), pair_key(1, P)),
                  after.pairs.key.end())
            << "step " << k;
    }
    const State& s = sim.state();
    std::printf(
        "[measured] half-step heat recomputed: %.6g vs E_h %.6g (%.3g relative), %d "
        "reversals, %lld bouncing pair-solves\n",
        booked, s.ledger.E_h, booked / s.ledger.E_h - 1.0, bounces,
        static_cast<long long>(s.friction.bouncing_pairs));
    EXPECT_GE(s.friction.bouncing_pairs, 2) << "the scene should bounce at its turning points";
    EXPECT_EQ(bounces, s.friction.bouncing_pairs);
    EXPECT_NEAR(booked / s.ledger.E_h, 1.0, 1e-10);
}

// ---- mu_f from the plate forces --------------------------------------------------------

namespace {

// Two 16 x 6 unbreakable blocks with lsm friction, dragged fast (0.003 Vp) at dt 0.1: the
// scene of the plate-force and fault-slip tests.
Params small_sheared_fault() {
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    p.material.r_break.block = kUnbreakable;
    p.loading.plate_speed_vp = 0.003;
    p.friction.method = FrictionMethod::lsm;
    p.time.dt = 0.1;
    return p;
}

}  // namespace

// Eq. 95 with Eq. 83: mu_f = plate shear / plate normal, both the mean force of the block on
// one plate particle, taken from the forces of the same instant (not from the applied load).
// Halving both is exact in binary, so the ratio is the same bits as -(F1 - F2).x/(F1 - F2).z.
// The time-weighted statistics follow bit for bit from the values of each step.
TEST(FrictionCoefficient, PlateShearOverInstantaneousPlateNormalBitForBit) {
    Simulation sim(build_two_blocks(small_sheared_fault()));
    const Model& m = sim.model();
    double weight = 0.0, sum = 0.0, sq = 0.0;
    int loaded = 0, off_load = 0;
    for (int k = 0; k < 4000; ++k) {
        sim.step();
        const Observables& o = sim.observables();
        const Workspace& ws = sim.workspace();
        double x1 = 0.0, z1 = 0.0, x2 = 0.0, z2 = 0.0;
        for (std::int32_t q : m.top_plate) {
            x1 += ws.fx[static_cast<std::size_t>(q)];
            z1 += ws.fz[static_cast<std::size_t>(q)];
        }
        for (std::int32_t q : m.bottom_plate) {
            x2 += ws.fx[static_cast<std::size_t>(q)];
            z2 += ws.fz[static_cast<std::size_t>(q)];
        }
        const double n1 = static_cast<double>(m.top_plate.size());
        const double n2 = static_cast<double>(m.bottom_plate.size());
        x1 /= n1;
        z1 /= n1;
        x2 /= n2;
        z2 /= n2;
        ASSERT_EQ(o.plate_normal, 0.5 * (z1 - z2)) << "step " << k;
        ASSERT_EQ(o.plate_shear, -0.5 * (x1 - x2)) << "step " << k;
        if (o.plate_normal == 0.0) continue;
        ASSERT_EQ(o.mu_f, o.plate_shear / o.plate_normal) << "step " << k;
        off_load += std::abs(o.plate_normal / m.normal_force - 1.0) > 1e-3;
        if (o.loaded) {
            ++loaded;
            weight += o.dt * 1.0;
            sum += o.dt * o.mu_f;
            sq += o.dt * o.mu_f * o.mu_f;
        }
    }
    const Ledger& L = sim.state().ledger;
    EXPECT_GT(loaded, 1000);
    // The instantaneous normal force differs from the applied load (ringing, slips) in many
    // steps: a mu_f from the applied load would not be these bits.
    EXPECT_GT(off_load, 100);
    EXPECT_EQ(L.mu_f_weight, weight);
    EXPECT_EQ(L.mu_f_sum, sum);
    EXPECT_EQ(L.mu_f_sq_sum, sq);
}

// ---- fault slip ----------------------------------------------------------------------------

// The event catalogue's fault slip: the mean x-displacement of the upper block's fault face
// minus the lower one's (Model::upper_face, lower_face), here recomputed from the positions
// step by step (minimum image across the periodic wrap). The drift moves each x by dt v_x
// exactly up to the rounding of x + dt v_x (half an ulp of length_x at most), and the wrap
// is exact: per step and face the two differ by at most ulp(length_x), so the sum over N steps
// by 2 N ulp(length_x) (2.8e-11 here, against a slip of 2.5; measured 9e-15).
TEST(FaultSlip, MeanDisplacementOfTheUpperFaceMinusTheLower) {
    Simulation sim(build_two_blocks(small_sheared_fault()));
    const Model& m = sim.model();
    ASSERT_FALSE(m.upper_face.empty());
    ASSERT_FALSE(m.lower_face.empty());
    auto mean_dx = [&](const std::vector<std::int32_t>& face, const std::vector<double>& before) {
        double sum = 0.0;
        for (std::int32_t q : face) {
            const auto i = static_cast<std::size_t>(q);
            sum += min_image(m, sim.state().x[i] - before[i]);
        }
        return sum / static_cast<double>(face.size());
    };
    const int steps = 4000;
    double slip = 0.0;
    for (int k = 0; k < steps; ++k) {
        const std::vector<double> before = sim.state().x;
        sim.step();
        slip += mean_dx(m.upper_face, before) - mean_dx(m.lower_face, before);
    }
    const double bound = 2.0 * steps * (std::nextafter(m.length_x, 2 * m.length_x) - m.length_x);
    std::printf(
        "[measured] fault slip %.6f, recomputed from positions: difference %.3g (bound %.3g)\n",
        sim.state().ledger.fault_slip, sim.state().ledger.fault_slip - slip, bound);
    EXPECT_GT(slip, 0.1);
    EXPECT_NEAR(sim.state().ledger.fault_slip, slip, bound);
}

// ---- Eq. 92 ------------------------------------------------------------------------------

// F_n = 9 / (4 sqrt 3) sigma_n / (rho Vp^2) r0 (sigma in Pa, Vp in m/s, r0 = 1), against the
// same formula in long double (64-bit significand: its own error is ~2^-64 per operation,
// negligible) and against the closed forms that hold for the paper's rho = 3000 kg/m^3,
// Vp = 3 sqrt 3 km/s (F_n = sigma[MPa] sqrt 3 / 108000) and rho = 2700, Vp = 6 (F_n =
// sigma sqrt 3 / 129600). The double evaluation takes about 10 correctly rounded operations,
// each within the unit round-off u = 2^-53 of exact: relative error below 10 u; the closed
// forms see Vp = 3 sqrt 3 itself rounded (2 u in Vp^2) and their own 3 roundings. Bound 16 u.
TEST(Units, Eq92ToRoundOffAtSeveralLoads) {
    struct Case {
        double sigma, rho, vp;
    };
    const Case cases[] = {{25, 3000, 3 * std::sqrt(3.0)},
                          {150, 3000, 3 * std::sqrt(3.0)},
                          {300, 3000, 3 * std::sqrt(3.0)},
                          {1470, 3000, 3 * std::sqrt(3.0)},
                          {300, 2700, 6.0},
                          {40, 2650, 5.5},
                          {1000, 3300, 8.1},
                          {0.5, 1000, 1.5}};
    for (const Case& c : cases) {
        const double got = normal_force_from_mpa(c.sigma, c.rho, c.vp);
        const long double s = static_cast<long double>(c.sigma) * 1.0e6L;
        const long double v = static_cast<long double>(c.vp) * 1.0e3L;
        const long double ref =
            9.0L / (4.0L * std::sqrt(3.0L)) * s / (static_cast<long double>(c.rho) * v * v);
        EXPECT_LT(std::abs(static_cast<long double>(got) / ref - 1.0L), 16 * kU)
            << "sigma " << c.sigma << " rho " << c.rho << " vp " << c.vp;
        if (c.rho == 3000 && c.vp == 3 * std::sqrt(3.0)) {
            EXPECT_LT(std::abs(got / (c.sigma * std::sqrt(3.0) / 108000.0) - 1.0), 16 * kU);
        }
        if (c.rho == 2700 && c.vp == 6.0) {
            EXPECT_LT(std::abs(got / (c.sigma * std::sqrt(3.0) / 129600.0) - 1.0), 16 * kU);
        }
    }
    // Linear in sigma, inverse in rho and Vp^2 (exact scalings by 2 and 4 in binary).
    const double f = normal_force_from_mpa(300, 3000, 5.0);
    EXPECT_EQ(normal_force_from_mpa(600, 3000, 5.0), 2 * f);
    EXPECT_EQ(normal_force_from_mpa(300, 6000, 5.0), f / 2);
    EXPECT_NEAR(normal_force_from_mpa(300, 3000, 10.0) / (f / 4), 1.0, 16 * kU);
}

// ---- heat of a steadily sheared contact ---------------------------------------------------

// A free particle squeezed between one particle of each plate (independent load, Eq. 82,
// F_n = 2^-7 per plate particle, so the overlap is 2^-7 r0 and the stack starts in exact
// equilibrium); the plates slide at +-V and the free particle, pulled equally both ways by
// point symmetry, stays at rest. Each contact then slides at V against the dynamic friction
// mu N (Eq. 10, N = k (r0 - r)): the work of friction, the heat (Eqs. 75-77), is
// 2 contacts x mu F_n V per unit time (Eq. 96: E_th = mu N 2V t, with N the plate's normal
// force), E_h = 2 mu F_n V t. As the plates move the contact normals tilt by
// theta = V t / r (r ~ r0); the plates, rigid to friction, keep N cos(theta) = F_n and the
// slip rate is V cos(theta), so the heat rate stays mu F_n V up to terms of order theta^2
// (the plates' vertical motion as the stack thins); the mid-point booking is exact for
// constant f. Integrated, the relative deviation stays below theta(t)^2: the bound (V t)^2,
// 9e-9 at t = 100 (measured 3e-9; the stack's symmetric state is unstable and the free particle
// leaves it near t = 170, so the run stops well before). lsm only: the per-pair iterative
// method does not solve this coupled pair (each contact alone can stick, so the Jacobi sweeps
// hold both: the paper's Appendix), and cundall's springs store energy while loading.
TEST(FrictionHeat, ShearedContactHeatsAtMuNTimesSlipRate) {
    Params p;
    p.material.mu = 0.5;
    p.material.viscosity = 0.0;
    p.friction.method = FrictionMethod::lsm;
    p.time.dt = 0.1;
    const double overlap = std::ldexp(1.0, -7);
    Scene sc = build_custom(
        p, 0.0, {0.0, 0.0, 0.0}, {0.0, 1.0 - overlap, 2 * (1.0 - overlap)},
        {ParticleKind::bottom_plate, ParticleKind::free, ParticleKind::top_plate}, {}, {1, 1, 1});
    const double V = std::ldexp(1.0, -20);
    sc.model.normal_force = overlap;  // k (r0 - r) with k = 1: equilibrium
    sc.model.plate_speed = V;
    sc.state.vx = {-V, 0.0, V};
    Simulation sim(std::move(sc));
    for (int k = 0; k < 1000; ++k) sim.step();
    const State& s = sim.state();
    const double t = s.time;
    const double expect = 2.0 * 0.5 * overlap * V * t;
    const double bound = (V * t) * (V * t);
    std::printf(
        "[measured] E_h / (2 mu F_n V t) - 1 = %.3g, E_th / (2 mu F_n V t) - 1 = %.3g "
        "(bound %.3g)\n",
        s.ledger.E_h / expect - 1.0, s.ledger.E_th / expect - 1.0, bound);
    EXPECT_NEAR(s.ledger.E_h / expect, 1.0, bound);
    EXPECT_NEAR(s.ledger.E_th / expect, 1.0, bound);
    EXPECT_EQ(s.friction.static_pairs, 0) << "both contacts slide throughout";
    EXPECT_EQ(s.friction.sliding_pairs, 2 * s.friction.solves);
    EXPECT_EQ(s.ledger.E_h_neg, 0.0);
    // Half of each pair's heat goes to each particle: the free particle takes half of all
    // (the sums differ only by round-off, 1e-16 per addition over 4000 additions).
    EXPECT_NEAR(s.heat[1] / s.ledger.E_h, 0.5, 1e-12);
}

// ---- repulsion cutoff ----------------------------------------------------------------------

// Unbonded pairs (Eq. 6 with R = r0): force -k (r - r0) along e_r while r < r0, nothing at
// or beyond r0 (the contact cutoff), however close; checked on the law and through the force
// pass with the contact search (which must not report the pair as touching).
TEST(Repulsion, ZeroFromTheCutoffOnAndRepulsiveJustInside) {
    const RepulsionLaw law{1.0, 1.0};
    const double outside[] = {1.0, std::nextafter(1.0, 2.0), 1.0 + 1e-9, 1.001, 1.05, 1.2, 1.29,
                              1.5};
    const double inside[] = {std::nextafter(1.0, 0.0), 1.0 - 1e-9, 0.999, 0.95, 0.8};
    for (double r : outside) {
        EXPECT_EQ(law.force_along_er(r), 0.0) << r;
        EXPECT_EQ(law.energy(r), 0.0) << r;
    }
    for (double r : inside) {
        EXPECT_EQ(law.force_along_er(r), 1.0 - r) << r;  // exact: r in [1/2, 1] (Sterbenz)
        EXPECT_GT(law.force_along_er(r), 0.0) << r;
        EXPECT_EQ(law.energy(r), 0.5 * (1.0 - r) * (1.0 - r)) << r;
    }
    Params p;
    p.material.viscosity = 0.0;
    for (const bool touching : {false, true}) {
        for (double r : touching ? std::vector<double>(std::begin(inside), std::end(inside))
                                 : std::vector<double>(std::begin(outside), std::end(outside))) {
            Scene sc = build_custom(p, 0.0, {0.0, r}, {0.0, 0.0},
                                    {ParticleKind::free, ParticleKind::free}, {}, {1, 1});
            Workspace ws;
            for (auto* v : {&ws.fx, &ws.fz}) v->assign(2, 0.0);
            update_contacts(sc.model, sc.state, ws);
            const double ep = compute_elastic_forces(sc.model, sc.state, ws);
            EXPECT_EQ(ws.contacts.size(), touching ? 1u : 0u) << r;
            if (touching) {
                EXPECT_LT(ws.fx[0], 0.0) << "particle 0 pushed away from 1, r " << r;
                EXPECT_EQ(ws.fx[1], -ws.fx[0]);
                EXPECT_EQ(ws.fx[1], 1.0 - r) << r;
                EXPECT_GT(ep, 0.0);
            } else {
                EXPECT_EQ(ws.fx[0], 0.0) << r;
                EXPECT_EQ(ws.fx[1], 0.0) << r;
                EXPECT_EQ(ep, 0.0) << r;
            }
        }
    }
}
