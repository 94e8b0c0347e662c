// Physics of the core: force laws, integrator, energy ledger, plates, lattice waves.
// Every tolerance says where it comes from.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <vector>

#include "lsm/balanced_split.hpp"
#include "lsm/contacts.hpp"
#include "lsm/digest.hpp"
#include "lsm/forces.hpp"
#include "lsm/parallel.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

Params quiet_params(double dt = 0.05) {
    Params p;
    p.material.viscosity = 0.0;
    p.material.mu = 0.0;
    p.material.r_break.block = kUnbreakable;
    p.time.dt = dt;
    return p;
}

// Two free particles joined by one bond along x, at separation r.
Scene dimer(const Params& p, double r, double breaking = kUnbreakable) {
    Params q = p;
    q.material.r_break.block = breaking;
    return build_custom(q, 0.0, {0.0, r}, {0.0, 0.0}, {ParticleKind::free, ParticleKind::free},
                        {Bond{0, 1, 0}}, {0, 0});
}

}  // namespace

// ---- force laws ------------------------------------------------------------------------

TEST(ForceLaws, TwoParticleBondByHand) {
    // Eq. 6 with k = 1, r0 = 1: particles at (0,0) and (0.6, 0.8), r = 1 exactly... use
    // (0.9, 1.2): r = 1.5, stretch 0.5; the force on particle 0 points to particle 1 with
    // magnitude 0.5: (0.3, 0.4). Energy 1/2 * 0.25 = 0.125 (Eq. 1 without V0).
    Params p = quiet_params();
    Scene sc = build_custom(p, 0.0, {0.0, 0.9}, {0.0, 1.2},
                            {ParticleKind::free, ParticleKind::free}, {Bond{0, 1, 0}}, {0, 0});
    Workspace ws;
    for (auto* v : {&ws.fx, &ws.fz}) v->assign(2, 0.0);
    const double ep = compute_elastic_forces(sc.model, sc.state, ws);
    EXPECT_NEAR(ws.fx[0], 0.3, 1e-15);
    EXPECT_NEAR(ws.fz[0], 0.4, 1e-15);
    // Newton's third law, bit for bit (dx_ji == -dx_ij in IEEE arithmetic).
    EXPECT_EQ(ws.fx[1], -ws.fx[0]);
    EXPECT_EQ(ws.fz[1], -ws.fz[0]);
    EXPECT_NEAR(ep, 0.125, 1e-15);
}

TEST(ForceLaws, ForceIsMinusEnergyGradient) {
    // Central finite difference of the energy: error O(eps^2 * E''') = 0 for a parabola, so
    // only round-off (~1e-16 / eps ~ 1e-10) remains; 1e-8 leaves margin.
    const BondLaw bond{1.0, 1.0};
    const RepulsionLaw rep{1.0, 1.0};
    const double eps = 1e-6;
    for (double r : {0.7, 0.95, 1.0 - 1e-3, 1.05, 1.3}) {
        EXPECT_NEAR(bond.force_along_er(r),
                    -(bond.energy(r + eps) - bond.energy(r - eps)) / (2 * eps), 1e-8);
        if (std::abs(r - 1.0) > 2 * eps) {
            EXPECT_NEAR(rep.force_along_er(r),
                        -(rep.energy(r + eps) - rep.energy(r - eps)) / (2 * eps), 1e-8);
        }
    }
    // Unbonded pairs do not attract (Eq. 6 with R = r0).
    EXPECT_EQ(rep.force_along_er(1.2), 0.0);
    EXPECT_EQ(rep.energy(1.2), 0.0);
    EXPECT_GT(rep.force_along_er(0.9), 0.0);
}

TEST(ForceLaws, BondBreaksAtRBreakWithFractureEnergyBooked) {
    // Two particles flying apart at relative speed 0.02: the bond must break in the first
    // step whose r(t) exceeds r_break = 1.1 (Eq. 2), and E_f must equal 1/2 k (r - r0)^2 at t.
    Params p = quiet_params(0.01);
    Scene sc = dimer(p, 1.0, 1.1);
    // Relative speed 0.2: the stretch amplitude 0.2/sqrt(2) = 0.14 exceeds r_break - r0.
    sc.state.vx = {-0.1, 0.1};
    Simulation sim(std::move(sc));
    double r_prev = 1.0;
    for (int k = 0; k < 200000 && sim.state().ledger.bonds_broken == 0; ++k) {
        sim.step();
        const double r = sim.state().x[1] - sim.state().x[0];  // r at the new time t
        if (sim.state().ledger.bonds_broken == 0) {
            EXPECT_LE(r, 1.1);
        } else {  // broke at this t: the first time r exceeded r_break
            EXPECT_GT(r, 1.1);
            EXPECT_LE(r_prev, 1.1);
            EXPECT_DOUBLE_EQ(sim.state().ledger.E_f, 0.5 * (r - 1.0) * (r - 1.0));
        }
        r_prev = r;
    }
    ASSERT_EQ(sim.state().ledger.bonds_broken, 1);
    // Irreversible: pushed back together they repel (unbonded) but never re-bond.
    EXPECT_EQ(sim.state().bond_broken[0], 1);
    // Energy is conserved through the break: E_ke + E_p + E_f = E0 up to the O(dt^2) Verlet
    // fluctuation (omega dt / 2)^2 / (1 - (omega dt/2)^2) with omega = sqrt(2k/M).
    const double hw = std::sqrt(2.0) * 0.01 / 2;
    EXPECT_LT(sim.observables().energy_error, hw * hw / (1 - hw * hw));
}

// ---- integrator ------------------------------------------------------------------------

TEST(Integrator, DimerOscillatesWithPeriodOfReducedMass) {
    // Relative coordinate: reduced mass M/2, so omega = sqrt(2k/M), T = 2 pi sqrt(M/(2k)).
    // Velocity Verlet has omega_num = (2/dt) asin(omega dt/2): period error (omega dt)^2/24
    // = 8.3e-6 at dt = 0.01. We check the measured period against the exact T within 2x that
    // and against the discrete-map prediction within the zero-crossing interpolation error.
    const double dt = 0.01;
    Params p = quiet_params(dt);
    Scene sc = dimer(p, 1.05);
    Simulation sim(std::move(sc));
    std::vector<double> crossings;
    double prev = 0.05, prev_t = 0.0;
    while (crossings.size() < 41) {
        sim.step();
        const double t = sim.state().time;
        const double u = sim.state().x[1] - sim.state().x[0] - 1.0;
        if (prev > 0 && u <= 0) crossings.push_back(prev_t + (t - prev_t) * prev / (prev - u));
        prev = u;
        prev_t = t;
    }
    const double T_meas = (crossings.back() - crossings.front()) / 40.0;
    const double omega = std::sqrt(2.0);
    const double T = 2 * std::numbers::pi / omega;
    const double T_verlet = 2 * std::numbers::pi / ((2 / dt) * std::asin(omega * dt / 2));
    std::printf("[measured] dimer period %.9f, exact %.9f, Verlet map %.9f\n", T_meas, T, T_verlet);
    EXPECT_NEAR(T_meas / T - 1.0, 0.0, 2 * (omega * dt) * (omega * dt) / 24);
    // Linear interpolation of a sine between samples: error ~ (omega dt)^2 / 8 * dt per
    // crossing, spread over 40 periods: < 1e-6 relative.
    EXPECT_NEAR(T_meas / T_verlet - 1.0, 0.0, 1e-6);
}

namespace {
// A periodic block of free particles with small random velocities: a linear lattice.
Scene thermal_block(double dt, int nx, int nrows, unsigned seed, double amplitude = 1e-3) {
    Params p = quiet_params(dt);
    LatticeSpec spec;
    spec.nx = nx;
    spec.nrows = nrows;
    spec.fault_row = 0;
    spec.plates = false;
    spec.periodic_x = true;
    Scene sc = build_lattice(p, spec);
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> g(0.0, amplitude);
    for (std::size_t q = 0; q < sc.state.vx.size(); ++q) {
        sc.state.vx[q] = g(rng);
        sc.state.vz[q] = g(rng);
    }
    return sc;
}
}  // namespace

TEST(Integrator, FreeLatticeConservesEnergyWithinVerletBound) {
    // Small amplitude => linear normal modes. For one mode of frequency w, velocity Verlet
    // conserves H~ = 1/2 v^2 + 1/2 w^2 x^2 (1 - (w dt/2)^2) exactly, so the measured energy
    // stays within a relative band (w dt/2)^2 / (1 - (w dt/2)^2); the worst mode has
    // w_max = sqrt(6) (docs/MODEL.md, "Units and interactions"). The bound holds for any mixture of
    // modes, for all time (no drift). At dt = 0.1: 0.0153.
    for (double dt : {0.05, 0.1}) {
        Simulation sim(thermal_block(dt, 16, 12, 7));
        const double hw = std::sqrt(6.0) * dt / 2;
        const double bound = hw * hw / (1 - hw * hw);
        double worst = 0.0;
        for (int k = 0; k < 4000; ++k) {
            sim.step();
            worst = std::max(worst, sim.observables().energy_error);
        }
        std::printf("[measured] free lattice dt %.2f: max energy error %.3g (bound %.3g)\n", dt,
                    worst, bound);
        EXPECT_LT(worst, bound) << "dt = " << dt;
        EXPECT_GT(worst, 0.0);  // the measured band is real, not zero by construction
    }
}

TEST(Integrator, TimeReversalReturnsToStart) {
    // Velocity Verlet is time-reversible: from (x_N, -v_N) N steps return to x_0. Only
    // round-off separates the two (1e-16 per operation, grown mildly over 2000 steps of a
    // linear lattice): 1e-11 r0.
    const double dt = 0.1;
    Scene sc = thermal_block(dt, 12, 8, 3, 1e-2);
    const std::vector<double> x0 = sc.state.x, z0 = sc.state.z;
    Simulation sim(std::move(sc));
    const int N = 1000;
    for (int k = 0; k < N; ++k) sim.step();
    // The State holds synchronised velocities: velocity Verlet reversed is the same map with
    // v negated.
    State s = sim.state();
    for (std::size_t q = 0; q < s.x.size(); ++q) {
        s.vx[q] = -s.vx[q];
        s.vz[q] = -s.vz[q];
    }
    sim.set_state(s);
    for (int k = 0; k < N; ++k) sim.step();
    double err = 0.0;
    for (std::size_t q = 0; q < x0.size(); ++q) {
        double dx = sim.state().x[q] - x0[q];
        dx -= 12.0 * std::round(dx / 12.0);
        err = std::max({err, std::abs(dx), std::abs(sim.state().z[q] - z0[q])});
    }
    std::printf("[measured] time reversal: max position error %.3g r0 after 2 x %d steps\n", err,
                N);
    EXPECT_LT(err, 1e-11);
}

TEST(Lattice, CompressionalWaveSpeedIsSqrtNineEighths) {
    // A plane P wave travelling along z in a column periodic in x (uniaxial strain, so no
    // Poisson expansion): a Gaussian displacement pulse (sigma = 12 rows) splits into two
    // halves; we time the upward half's peak at two rows 120 rows apart. Long-wave speed is
    // sqrt(9/8) = 1.0607 (docs/MODEL.md, "Units and interactions"). The pulse's wavenumbers k ~
    // 1/sigma lose ~(k r0)^2/24 ~ 0.03% to lattice dispersion; peak picking on dt = 0.05 samples
    // with parabolic refinement is good to ~0.1%: tolerance 0.5%.
    const double dt = 0.05;
    Params p = quiet_params(dt);
    LatticeSpec spec;
    spec.nx = 4;
    spec.nrows = 600;
    spec.fault_row = 0;
    spec.plates = false;
    Scene sc = build_lattice(p, spec);
    const double rs = std::sqrt(3.0) / 2.0;
    const double z0 = 150 * rs, sigma = 12 * rs, amp = 1e-3;
    std::vector<double> zref = sc.state.z;
    for (std::size_t q = 0; q < sc.state.z.size(); ++q) {
        const double u = (zref[q] - z0) / sigma;
        sc.state.z[q] += amp * std::exp(-0.5 * u * u);
    }
    Simulation sim(std::move(sc));
    const int row1 = 250, row2 = 370;
    auto disp = [&](int row) {
        double s = 0.0;
        for (int c = 0; c < 4; ++c) {
            const auto q = static_cast<std::size_t>(row * 4 + c);
            s += sim.state().z[q] - zref[q];
        }
        return s / 4.0;
    };
    std::vector<double> t, u1, u2;
    while (sim.state().time < 300.0) {
        t.push_back(sim.state().time);
        u1.push_back(disp(row1));
        u2.push_back(disp(row2));
        sim.step();
    }
    auto peak_time = [&](const std::vector<double>& u) {
        const auto k = static_cast<std::size_t>(std::max_element(u.begin(), u.end()) - u.begin());
        const double a = u[k - 1], b = u[k], c = u[k + 1];
        return t[k] + 0.5 * dt * (a - c) / (a - 2 * b + c);
    };
    const double speed = (row2 - row1) * rs / (peak_time(u2) - peak_time(u1));
    std::printf("[measured] P-wave speed %.5f (sqrt(9/8) = %.5f)\n", speed, std::sqrt(9.0 / 8.0));
    EXPECT_NEAR(speed / std::sqrt(9.0 / 8.0), 1.0, 5e-3) << "measured " << speed;
}

// ---- energy ledger ---------------------------------------------------------------------

TEST(Ledger, ViscousDissipationEqualsEv) {
    // A lone particle coasting against F_v = -nu v: all kinetic energy lost must appear in
    // E_v. The mid-point booking makes this exact up to round-off (1e-15 relative per step).
    Params p = quiet_params(0.1);
    p.material.viscosity = 0.2;
    Scene sc = build_custom(p, 0.0, {0.0}, {0.0}, {ParticleKind::free}, {}, {0});
    sc.state.vx = {0.3};
    sc.state.vz = {-0.4};
    Simulation sim(std::move(sc));
    for (int k = 0; k < 500; ++k) sim.step();
    const double E0 = 0.5 * 0.25;
    // energy_error is taken at t, between the half steps, where E_v is complete up to t.
    EXPECT_LT(sim.observables().energy_error, 1e-13);
    EXPECT_LT(sim.observables().E_ke, 1e-6 * E0);  // exp(-2 nu t / M) = exp(-20): decayed
    // Continuous solution v0 exp(-nu t/M): the half-implicit / half-explicit kicks are a
    // second-order (trapezoidal) rule, relative error ~ (nu dt)^2 t nu / 12 per unit: at t = 10
    // well below 1e-3.
    Scene sc2 = build_custom(p, 0.0, {0.0}, {0.0}, {ParticleKind::free}, {}, {0});
    sc2.state.vx = {1.0};
    Simulation s2(std::move(sc2));
    for (int k = 0; k < 100; ++k) s2.step();
    EXPECT_NEAR(s2.state().vx[0] / std::exp(-0.2 * 10.0), 1.0, 1e-3);
}

namespace {
Params small_fault(double dt = 0.1) {
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 8;
    p.material.mu = 0.8;
    p.material.viscosity = 0.064;
    p.material.r_break.block = 1.1;
    p.loading.sigma_n_mpa = 300.0;
    p.friction.method = FrictionMethod::none;
    p.time.dt = dt;
    return p;
}
}  // namespace

TEST(Ledger, PlatesDoTheWorkTheLedgerBooks) {
    // Loading the flat fault from rest: the plates' work must reappear as kinetic, potential
    // and viscous energy. The only imbalance is the Verlet potential-energy quadrature,
    // O((w dt)^2) of the energy in fast modes; the paper's criterion is < 1e-3 (E1).
    Simulation sim(build_two_blocks(small_fault()));
    for (int k = 0; k < 3000; ++k) sim.step();
    const Ledger& L = sim.state().ledger;
    EXPECT_GT(L.W_ext(), 0.0);
    EXPECT_GT(L.E_v, 0.0);
    EXPECT_LT(L.max_energy_error(), 1e-3);
    EXPECT_LT(L.max_energy_error(), 3e-4);  // measured 1.29e-4: about twice that
    // Independent mode (Eq. 82): the drive's net vertical force on the top plate is -n F_n,
    // so W_top = n F_n times the plate's descent, up to the mid-point vs drift quadrature
    // (relative O(dt^2 * plate acceleration / velocity) ~ 1e-3 at most here).
    const Model& m = sim.model();
    const double z_top0 = (m.nrows - 1) * m.row_spacing;
    const double descent = z_top0 - sim.state().z[static_cast<std::size_t>(m.top_plate[0])];
    EXPECT_GT(descent, 0.0);
    // Measured 2.1e-3; bound 5e-3.
    EXPECT_NEAR(L.W_top / (static_cast<double>(m.nx) * m.normal_force * descent), 1.0, 5e-3);
    // The load is carried across the fault: the mean normal force per plate particle
    // approaches F_n (damped by viscosity; 5% after 300 time units of ringing).
    EXPECT_NEAR(sim.observables().plate_normal / m.normal_force, 1.0, 0.05);
    // Measured 5.9e-5 at this instant (deterministic): 3x that.
    EXPECT_NEAR(sim.observables().plate_normal / m.normal_force, 1.0, 2e-4);
}

TEST(Plates, SymmetricModeMovesPlatesOppositely) {
    // Eq. 81: both plates get the same net force magnitude, so their displacements mirror.
    Params p = small_fault();
    p.loading.mode = LoadMode::symmetric;
    Simulation sim(build_two_blocks(p));
    for (int k = 0; k < 500; ++k) sim.step();
    const Model& m = sim.model();
    const double top =
        sim.state().z[static_cast<std::size_t>(m.top_plate[0])] - (m.nrows - 1) * m.row_spacing;
    const double bot = sim.state().z[static_cast<std::size_t>(m.bottom_plate[0])];
    EXPECT_LT(top, 0.0);
    EXPECT_NEAR(top, -bot, 1e-12);
    // Plates keep their prescribed horizontal speed exactly.
    EXPECT_EQ(sim.state().vx[static_cast<std::size_t>(m.top_plate[0])], m.plate_speed);
    EXPECT_EQ(sim.state().vx[static_cast<std::size_t>(m.bottom_plate[3])], -m.plate_speed);
}

// ---- unit conversion -------------------------------------------------------------------

TEST(Units, Eq92CheckValues) {
    // docs/MODEL.md, "Units and interactions" check values (6 decimals): tolerance half a unit of
    // the last digit.
    const double rho = 3000.0, vp = 3.0 * std::sqrt(3.0);
    EXPECT_NEAR(normal_force_from_mpa(25, rho, vp), 0.000401, 5e-7);
    EXPECT_NEAR(normal_force_from_mpa(150, rho, vp), 0.002406, 5e-7);
    EXPECT_NEAR(normal_force_from_mpa(300, rho, vp), 0.004811, 5e-7);
    EXPECT_NEAR(normal_force_from_mpa(400, rho, vp), 0.006415, 5e-7);
    EXPECT_NEAR(normal_force_from_mpa(1470, rho, vp), 0.023575, 5e-7);
    // Plate speed 0.00024 Vp with the model Vp = sqrt(9/8).
    EXPECT_NEAR(0.00024 * model_vp(), 0.000254558, 5e-10);
}

// ---- contacts and determinism ----------------------------------------------------------

TEST(Contacts, VerletListFindsExactlyTheTouchingUnbondedPairs) {
    // Brute force over all pairs at many instants of a loading run with breaking bonds.
    Params p = small_fault();
    p.material.r_break.block = 1.02;  // weak: bonds break, new faces appear
    p.loading.sigma_n_mpa = 1470.0;
    p.loading.plate_speed_vp = 0.02;
    Simulation sim(build_two_blocks(p));
    const Model& m = sim.model();
    for (int k = 0; k < 1500; ++k) {
        sim.step();
        if (k % 100 != 0) continue;
        std::set<std::uint64_t> expect;
        const State& s = sim.state();
        for (std::int32_t i = 0; i < m.n; ++i)
            for (std::int32_t j = i + 1; j < m.n; ++j) {
                const double dx = min_image(
                    m, s.x[static_cast<std::size_t>(i)] - s.x[static_cast<std::size_t>(j)]);
                const double dz =
                    s.z[static_cast<std::size_t>(i)] - s.z[static_cast<std::size_t>(j)];
                if (dx * dx + dz * dz >= 1.0) continue;
                bool bonded = false;
                for (std::int32_t q = m.slot_begin[static_cast<std::size_t>(i)];
                     q < m.slot_begin[static_cast<std::size_t>(i) + 1]; ++q)
                    if (m.slots[static_cast<std::size_t>(q)].other == j &&
                        !s.bond_broken[static_cast<std::size_t>(
                            m.slots[static_cast<std::size_t>(q)].bond)])
                        bonded = true;
                if (!bonded) expect.insert(pair_key(i, j));
            }
        Workspace ws = sim.workspace();
        update_contacts(m, s, ws);
        std::set<std::uint64_t> got;
        for (const Contact& c : ws.contacts) got.insert(pair_key(c.i, c.j));
        EXPECT_EQ(got, expect) << "step " << k;
    }
    EXPECT_GT(sim.state().ledger.bonds_broken, 0);
}

TEST(Determinism, SameBitsForAnyThreadCount) {
    // Per-particle gathers and fixed-block reductions: results do not depend on threads.
    Params p = small_fault();
    p.material.r_break.block = 1.02;
    p.loading.sigma_n_mpa = 1470.0;
    std::string digest[2];
    for (int t = 1; t <= 2; ++t) {
        omp_set_num_threads(t);
        Simulation sim(build_two_blocks(p));
        for (int k = 0; k < 800; ++k) sim.step();
        digest[t - 1] = state_digest(sim.state());
    }
    omp_set_num_threads(1);
    EXPECT_EQ(digest[0], digest[1]);
    EXPECT_EQ(digest[0].size(), 64u);
}

TEST(Determinism, SumAndMaxInOnePassAreTheSeparatePassesBits) {
    // parallel.hpp: deterministic_sum_and_max_of must give deterministic_sum_of's sum bit for
    // bit (the ledger's E_ke and so every digest rest on it) and max_of's maximum (exact in any
    // order), a NaN passed over as max_of passes it over; on one thread and on two (the
    // blocks split over the threads), at sizes around the block and the lane counts.
    const ParallelThresholds saved = parallel_thresholds();
    parallel_thresholds() = ParallelThresholds{1, 1};
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-3.0, 3.0);
    for (const std::int32_t n : {0, 1, 7, 8, 9, kSumBlock - 1, kSumBlock, kSumBlock + 3, 20000}) {
        std::vector<double> v(static_cast<std::size_t>(n)), mask(v.size()), top(v.size());
        for (std::size_t p = 0; p < v.size(); ++p) {
            v[p] = u(rng);
            mask[p] = p % 5 == 3 ? 0.0 : 1.0;
            top[p] = v[p] * v[p] * mask[p];
        }
        if (n > 9) {
            v[5] = 100.0;  // the largest |v|^2, on a masked particle: not the maximum
            mask[5] = 0.0;
            top[5] = 0.0;
            top[6] = std::numeric_limits<double>::quiet_NaN();  // passed over by both
        }
        if (n > 0) {
            top.back() = 50.0;  // the maximum, in the last block's tail where n % 8 != 0
        }
        Workspace ws;
        const double* pv = v.data();
        const double* pt = top.data();
        const auto value = [=](std::int32_t p) { return 0.5 * pv[p] * pv[p]; };
        const auto topv = [=](std::int32_t p) { return pt[p]; };
        for (int threads = 1; threads <= 2; ++threads) {
            omp_set_num_threads(threads);
            const double sum = deterministic_sum_of(ws, n, value);
            const SumAndMax both = deterministic_sum_and_max_of(ws, n, value, topv);
            EXPECT_EQ(std::bit_cast<std::uint64_t>(both.sum), std::bit_cast<std::uint64_t>(sum))
                << n << " " << threads;
            EXPECT_EQ(std::bit_cast<std::uint64_t>(both.max),
                      std::bit_cast<std::uint64_t>(max_of(n, top.data())))
                << n << " " << threads;
        }
        // not v[5]'s masked |v|^2 (1e4), but the last particle's
        EXPECT_EQ(deterministic_sum_and_max_of(ws, n, value, topv).max, n > 0 ? 50.0 : 0.0);
    }
    omp_set_num_threads(1);
    parallel_thresholds() = saved;
}

TEST(BalancedSplit, SharesFollowSpeedUntilTheThreadsEndTogether) {
    // balanced_split.hpp: a range whose second half costs 1.5x its first (the 256 x 256 bond
    // pass's rows, then its diagonals), on two threads of which the second runs at 0.8x the
    // first's speed. An equal split leaves thread 0 waiting for ~45 % of the pass; the shares'
    // fixed point is the two ending together. From the smoothing (a quarter of the error per
    // pass) 40 passes leave well under 1 % of that gap: 2 % is the bound asserted.
    const std::int64_t n = 100000;
    const auto cost = [&](std::int64_t lo, std::int64_t hi) {  // of items [lo, hi)
        const std::int64_t h = n / 2;
        const double cheap = static_cast<double>(std::max<std::int64_t>(0, std::min(hi, h) - lo));
        const double dear = static_cast<double>(std::max<std::int64_t>(0, hi - std::max(lo, h)));
        return cheap + 1.5 * dear;
    };
    const double speed[2] = {1.0, 0.8};
    BalancedSplit split;
    split.prepare(2);
    EXPECT_DOUBLE_EQ(split.share(0), 0.5);
    double t[2] = {0.0, 0.0};
    for (int pass = 0; pass < 40; ++pass) {
        for (int k = 0; k < 2; ++k) {
            const std::int64_t lo = split.bound(k, 2, n), hi = split.bound(k + 1, 2, n);
            t[k] = cost(lo, hi) / speed[k];
            split.record(k, hi - lo, t[k]);
        }
        if (pass == 0) {
            EXPECT_GT(t[1], 1.4 * t[0]);  // the equal split's imbalance
        }
        split.update();
    }
    EXPECT_NEAR(t[1] / t[0], 1.0, 0.02);
    EXPECT_GT(split.share(0), 0.5);  // the faster thread on the cheaper items takes more
    EXPECT_NEAR(split.share(0) + split.share(1), 1.0, 1e-12);
    EXPECT_EQ(split.bound(0, 2, n), 0);
    EXPECT_EQ(split.bound(2, 2, n), n);

    // A thread that stalls is not starved: no share below kMinFraction of an equal one.
    for (int pass = 0; pass < 100; ++pass) {
        split.record(0, 1000, 1e-3);
        split.record(1, 1000, 10.0);
        split.update();
    }
    EXPECT_GE(split.share(1), BalancedSplit::kMinFraction / 2.0 - 1e-12);
    EXPECT_LT(split.share(1), 0.2);
    // A pass with a thread that took no items changes nothing; another thread count starts
    // from equal shares, and a region of a count prepare() was not told splits equally.
    const double before = split.share(0);
    split.record(0, 1000, 1.0);
    split.record(1, 0, 1.0);
    split.update();
    EXPECT_EQ(split.share(0), before);
    EXPECT_EQ(split.bound(1, 3, 300), 100);
    split.prepare(3);
    EXPECT_DOUBLE_EQ(split.share(2), 1.0 / 3.0);
}

TEST(Determinism, ForcesAreTheSameBitsForAnySplitOfThePasses) {
    // The bond pass and the force gather split their ranges by measured speed (Workspace's
    // bond_split, gather_split): where a stretch begins must change no bit of F_I or E_p.
    // Shares driven to the floor on either side, against one thread.
    Params p = small_fault();
    p.geometry.nx = 64;
    p.geometry.block_rows = 32;
    Scene scene = build_two_blocks(p);
    const Model& m = scene.model;
    State s = scene.state;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-0.01, 0.01);
    for (std::size_t i = 0; i < s.x.size(); ++i) {  // strained: every bond carries a force
        s.x[i] += u(rng);
        s.z[i] += u(rng);
    }
    const auto forces = [&](Workspace& ws) {  // F_I and E_p as bit patterns
        ws.fx.resize(s.x.size());             // (sized by the Simulation's set_state)
        ws.fz.resize(s.x.size());
        const double ep = compute_elastic_forces(m, s, ws);
        std::vector<std::uint64_t> bits{std::bit_cast<std::uint64_t>(ep)};
        for (const auto* v : {&ws.fx, &ws.fz})
            for (const double x : *v) bits.push_back(std::bit_cast<std::uint64_t>(x));
        return bits;
    };
    omp_set_num_threads(1);
    Workspace one;
    const std::vector<std::uint64_t> reference = forces(one);
    ASSERT_EQ(reference.size(), 2 * s.x.size() + 1);
    const ParallelThresholds saved = parallel_thresholds();
    parallel_thresholds() = ParallelThresholds{1, 1};
    omp_set_num_threads(2);
    for (const int slow : {0, 1}) {
        Workspace ws;
        for (int pass = 0; pass < 30; ++pass) {
            EXPECT_EQ(forces(ws), reference) << "slow thread " << slow << " pass " << pass;
            // (each pass's own timing moves the shares back toward its speeds: five made-up
            // passes with a stalled thread after each keep them near the floor)
            for (BalancedSplit* split : {&ws.bond_split, &ws.gather_split})
                for (int k = 0; k < 5; ++k) {
                    split->record(slow, 1000, 10.0);
                    split->record(1 - slow, 1000, 1e-3);
                    split->update();
                }
        }
        EXPECT_LT(ws.bond_split.share(slow), 0.2);
        EXPECT_LT(ws.gather_split.share(slow), 0.2);
    }
    omp_set_num_threads(1);
    parallel_thresholds() = saved;
}

TEST(Determinism, OneThreadEntersNoOpenMpRegion) {
    // parallel.hpp: with one thread every loop takes its one-thread branch, whatever the
    // thresholds (a region of one thread ran the friction solve's passes ~3x slower); with
    // two, the thresholds decide. The bits are the same either way (the test above).
    const ParallelThresholds saved = parallel_thresholds();
    parallel_thresholds() = ParallelThresholds{1, 1};
    const auto regions = [] {
        std::atomic<int> inside{0};
        parallel_for_if(64, parallel_min_pairs(), [&](std::int64_t) {
            if (omp_get_level() > 0) inside.store(1);  // inside a region, even of one thread
        });
        return inside.load();
    };
    omp_set_num_threads(1);
    EXPECT_EQ(parallel_min_items(), std::numeric_limits<std::int32_t>::max());
    EXPECT_EQ(parallel_min_pairs(), std::numeric_limits<std::int64_t>::max());
    EXPECT_EQ(regions(), 0);
    omp_set_num_threads(2);
    EXPECT_EQ(parallel_min_items(), 1);
    EXPECT_EQ(parallel_min_pairs(), 1);
    EXPECT_EQ(regions(), 1);
    omp_set_num_threads(1);
    parallel_thresholds() = saved;
}

// ---- adaptive time step (Eqs. 98-100) -------------------------------------------------------

namespace {
Params adaptive_fault() {
    Params p = small_fault();
    p.time.policy = DtPolicy::adaptive;
    p.time.dt = 0.2;
    p.friction.method = FrictionMethod::lsm;
    p.loading.plate_speed_vp = 0.003;  // slips early in a short test
    p.material.r_break.block = kUnbreakable;
    // K and K' are particle speeds (Eqs. 98-99); scaled with the 12x faster plates, as the
    // defaults (2V and 4V of the paper's V = 0.00024 Vp) are.
    const double V = p.loading.plate_speed_vp * model_vp();
    p.time.adaptive.K = 2.0 * V;
    p.time.adaptive.K_prime = 4.0 * V;
    return p;
}
}  // namespace

TEST(AdaptiveDt, FollowsEq98AtRestAndInViolentMotion) {
    // At rest |v|max = 0 <= K: the next step is dt_max. With |v|max ~ 1 (>> K' = 1e-3) the
    // rule asks dt0 K'/|v|max ~ 2e-4 per step, so after one step the step is clamped to dt_min.
    Params p = quiet_params(0.2);
    p.time.policy = DtPolicy::adaptive;
    Scene rest = thermal_block(0.2, 8, 6, 1, 0.0);
    rest.model.params.time = p.time;
    Simulation a(std::move(rest));
    a.step();
    EXPECT_EQ(a.state().dt.next, p.time.adaptive.dt_max);
    Scene hot = thermal_block(0.2, 8, 6, 1, 0.5);
    hot.model.params.time = p.time;
    Simulation b(std::move(hot));
    for (int k = 0; k < 5; ++k) b.step();
    EXPECT_EQ(b.state().dt.next, p.time.adaptive.dt_min);
    EXPECT_GT(b.state().dt.redone, 0);  // 0.2 was too large for |v|max ~ 1: redone
}

TEST(AdaptiveDt, RedoneStepLeavesNoTrace) {
    // Whenever the adaptive run redid a step, the result must equal that step taken directly
    // with the final (halved) dt from the saved start: ledger, friction memory and counters
    // included, bit for bit (only the dt record differs: it counts the redo).
    const Params p = adaptive_fault();
    Simulation a(build_two_blocks(p));
    Params pf = p;
    pf.time.policy = DtPolicy::fixed;
    int checked = 0;
    for (int k = 0; k < 20000 && checked < 5; ++k) {
        const State before = a.state();
        a.step();
        if (a.state().dt.redone == before.dt.redone) continue;
        State s = before;
        // The halved step A finally took: before.dt.next / 2^k (exact; a difference of times
        // would not be).
        double dt = before.dt.next;
        while (before.time + dt != a.state().time && dt > 1e-6) dt *= 0.5;
        s.dt.next = dt;
        pf.time.dt = dt;  // a fixed-dt run takes its scenario's dt (set_state checks)
        Simulation b(build_two_blocks(pf));
        b.set_state(s);
        b.step();
        const State& A = a.state();
        const State& B = b.state();
        EXPECT_EQ(A.x, B.x);
        EXPECT_EQ(A.vx, B.vx);
        EXPECT_EQ(A.vz, B.vz);
        EXPECT_EQ(A.pairs.accel, B.pairs.accel);
        EXPECT_EQ(A.pairs.state, B.pairs.state);
        EXPECT_EQ(0, std::memcmp(&A.ledger, &B.ledger, sizeof(Ledger)));
        EXPECT_EQ(0, std::memcmp(&A.friction, &B.friction, sizeof(FrictionCounters)));
        ++checked;
    }
    EXPECT_EQ(checked, 5) << "the run should redo steps at slip onsets";
}

TEST(AdaptiveDt, FlatFaultBalancesEnergyWithFewerSteps) {
    // Same physics as fixed dt = 0.1 with fewer steps; the ledger balances to E1's 1e-3.
    Params p = adaptive_fault();
    Simulation a(build_two_blocks(p));
    while (a.state().time < 2000.0) a.step();
    Params pf = p;
    pf.time.policy = DtPolicy::fixed;
    pf.time.dt = 0.1;
    Simulation f(build_two_blocks(pf));
    while (f.state().time < 2000.0 - 0.05) f.step();
    std::printf(
        "[measured] adaptive: %lld steps (fixed 0.1: %lld), max energy error %.3g, E_h %.5g vs "
        "%.5g\n",
        static_cast<long long>(a.state().step), static_cast<long long>(f.state().step),
        a.state().ledger.max_energy_error(), a.state().ledger.E_h, f.state().ledger.E_h);
    EXPECT_LT(a.state().ledger.max_energy_error(), 1e-3);  // E1's criterion
    // ... and twice what the code achieves (measured 2.0e-4).
    EXPECT_LT(a.state().ledger.max_energy_error(), 4e-4);
    EXPECT_LT(a.state().step, f.state().step);
    EXPECT_EQ(a.state().friction.unconverged, 0);
    // Heat through the same slips: within 2% (different discretisations of the same events).
    EXPECT_NEAR(a.state().ledger.E_h / f.state().ledger.E_h, 1.0, 0.02);
}

// ---------------------------------------------------------------------------------------------
// The loading schedule (loading.schedule, params.hpp's load_at): the plates' speed and the normal
// stress as functions of the model time.
// ---------------------------------------------------------------------------------------------

namespace {

// A small flat fault with the paper's friction, slipping from its first hundreds of steps
// (V = 0.01 Vp): every path of the step the schedule touches (plates, F_n, E_th, mu_f).
Params schedule_fault(DtPolicy policy) {
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    p.loading.plate_speed_vp = 0.01;
    p.friction.method = FrictionMethod::lsm;
    p.time.policy = policy;
    p.time.dt = 0.1;
    if (policy == DtPolicy::adaptive) {  // K, K' with the plate speed, as the defaults are
        p.time.adaptive.K = 2.0 * p.loading.plate_speed_vp * model_vp();
        p.time.adaptive.K_prime = 4.0 * p.loading.plate_speed_vp * model_vp();
    }
    return p;
}

}  // namespace

TEST(Schedule, LoadAtFollowsSegmentsInheritsAndRamps) {
    LoadingParams l;
    l.plate_speed_vp = 1.0;
    l.sigma_n_mpa = 100.0;
    EXPECT_EQ(load_at(l, 5.0).plate_speed_vp, 1.0);  // no schedule: the constant keys
    l.schedule = {{10.0, kInherit, kInherit},
                  {10.0, 3.0, kInherit},
                  {10.0, 0.0, 200.0},
                  {10.0, -2.0, kInherit}};
    l.schedule_ramp = 2.0;
    // Segment 0 inherits both constant keys; segment starts are the durations summed.
    EXPECT_EQ(load_at(l, 0.0).plate_speed_vp, 1.0);
    EXPECT_EQ(load_at(l, 0.0).sigma_n_mpa, 100.0);
    EXPECT_EQ(segment_start(l, 2), 20.0);
    EXPECT_EQ(load_at(l, 9.5).segment, 0);
    // Ramps start at the boundary: half way between 1 and 3 at t = 11 (1 + 2 x 0.5, exact).
    EXPECT_EQ(load_at(l, 10.0).plate_speed_vp, 1.0);
    EXPECT_EQ(load_at(l, 11.0).plate_speed_vp, 2.0);
    EXPECT_EQ(load_at(l, 11.0).segment, 1);
    EXPECT_EQ(load_at(l, 12.0).plate_speed_vp, 3.0);
    // The hold inherits nothing it sets, sigma_n from its own key; the sense stays forward.
    EXPECT_EQ(load_at(l, 25.0).plate_speed_vp, 0.0);
    EXPECT_EQ(load_at(l, 25.0).sigma_n_mpa, 200.0);
    EXPECT_EQ(load_at(l, 25.0).direction, 1.0);
    // Reversed shear: sigma_n inherited from the hold, the sense backward once V < 0.
    EXPECT_EQ(load_at(l, 35.0).plate_speed_vp, -2.0);
    EXPECT_EQ(load_at(l, 35.0).sigma_n_mpa, 200.0);
    EXPECT_EQ(load_at(l, 35.0).direction, -1.0);
    // After the last segment its values hold.
    EXPECT_EQ(load_at(l, 1e6).plate_speed_vp, -2.0);
    EXPECT_EQ(load_at(l, 1e6).segment, 3);
    EXPECT_EQ(largest_speed_vp(l), 3.0);
    EXPECT_EQ(smallest_sigma_n_mpa(l), 100.0);
}

// A schedule of one segment with today's values is today's constant run: the same operations
// on the same numbers (load_at returns the constant keys' values, the plates are set to the
// speed they already have), hence the same State bits, for both time-step policies.
TEST(Schedule, OneSegmentEqualsTheConstantRunBitForBit) {
    for (DtPolicy policy : {DtPolicy::fixed, DtPolicy::adaptive}) {
        SCOPED_TRACE(to_string(policy));
        const Params constant = schedule_fault(policy);
        Params scheduled = constant;
        scheduled.loading.schedule = {{50.0, constant.loading.plate_speed_vp,
                                       constant.loading.sigma_n_mpa}};  // then its values hold
        Simulation a(build_two_blocks(constant));
        Simulation b(build_two_blocks(scheduled));
        for (int k = 0; k < 3000; ++k) {
            a.step();
            b.step();
        }
        ASSERT_GT(a.state().time, 50.0);       // past the segment's end
        ASSERT_GT(a.state().ledger.E_h, 0.0);  // the fault slid
        EXPECT_EQ(state_digest(a.state()), state_digest(b.state()));
        EXPECT_EQ(a.observables().mu_f, b.observables().mu_f);
    }
}

// Reversed shear on the flat fault is the mirror image x -> -x of forward shear: the lattice
// (rows at i and i + 1/2, periodic) and the flat fault map onto themselves. mu_f, measured in the
// sense the plates drive, is the same and the fault slip of the opposite sign, to rounding only:
// the mirror run adds the same terms in another particle order and its positions L - x round
// differently from x. Those differences (~ulp(L) = L 2^-52 per position per step) stay at
// rounding scale in steady sliding; the bound below allows their growth over the run.
TEST(Schedule, ReversedShearIsTheMirrorImage) {
    const Params forward = schedule_fault(DtPolicy::fixed);
    Params reversed = forward;
    reversed.loading.schedule = {{1.0, -forward.loading.plate_speed_vp, kInherit}};
    Simulation a(build_two_blocks(forward));
    Simulation b(build_two_blocks(reversed));
    double worst_mu = 0.0, worst_slip = 0.0;
    const int steps = 3000;
    for (int k = 0; k < steps; ++k) {
        a.step();
        b.step();
        if (a.observables().loaded && b.observables().loaded)
            worst_mu = std::max(worst_mu, std::abs(a.observables().mu_f - b.observables().mu_f));
        worst_slip = std::max(worst_slip,
                              std::abs(a.state().ledger.fault_slip + b.state().ledger.fault_slip));
    }
    ASSERT_GT(a.state().ledger.fault_slip, 0.5);  // it slid forward by half a spacing or more
    ASSERT_LT(b.state().ledger.fault_slip, -0.5);
    // One rounding of a position (ulp(L)/2 <= ulp(L), L = nx r0) per step, accumulated linearly
    // over the run: a force k ulp(L) against the plate load F_n for mu_f, ulp(L) for the slip.
    const Model& m = a.model();
    const double ulp_L = m.length_x * std::numeric_limits<double>::epsilon();
    EXPECT_LT(worst_mu, steps * m.k * ulp_L / m.normal_force);  // 2.2e-9 here; measured 2.8e-11
    EXPECT_LT(worst_slip, steps * ulp_L);                       // 1.1e-11 here; measured 3.8e-14
}

// A speed step without a ramp: the drive supplies the plates' kinetic energy change (booked in
// W_H), so the ledger's imbalance moves across the boundary step by rounding and the Verlet
// quadrature only, not by the plates' 1/2 M (V2^2 - V1^2) each.
TEST(Schedule, SpeedStepKeepsTheLedgerClosed) {
    Params p = schedule_fault(DtPolicy::fixed);
    const double V1 = p.loading.plate_speed_vp;
    p.loading.schedule = {{20.05, V1, kInherit}, {20.0, 2.0 * V1, kInherit}};
    Simulation sim(build_two_blocks(p));
    auto imbalance = [&] {
        const Observables& o = sim.observables();
        const Ledger& L = sim.state().ledger;
        return o.E_ke + o.E_p + L.E_f + L.E_v + L.E_h - L.W_ext() - L.E0;
    };
    double before = 0.0, jump = 0.0;
    const double plates =
        static_cast<double>(sim.model().top_plate.size() + sim.model().bottom_plate.size());
    while (sim.state().time < 20.0) {
        sim.step();
        before = imbalance();
    }
    sim.step();  // the step across t = 20.05: the plates at 2 V1 from its start
    jump = std::abs(imbalance() - before);
    const double V2 = 2.0 * V1 * model_vp(), V1m = V1 * model_vp();
    const double dKE = plates * 0.5 * sim.model().mass * (V2 * V2 - V1m * V1m);
    EXPECT_EQ(sim.state().vx[static_cast<std::size_t>(sim.model().top_plate[0])], V2);
    EXPECT_LT(jump, 1e-3 * dKE) << "jump " << jump << " dKE " << dKE;
}

// ---- machine stiffness (loading.machine_stiffness_mpa_per_r0) ---------------------------

namespace {
// The spring's stiffness in MPa/r0 whose Eq. 92 conversion is `k_model` (force per top plate
// particle per r0): Eq. 92 is linear in sigma_n.
double stiffness_mpa(const LoadingParams& l, double k_model) {
    return k_model / normal_force_from_mpa(1.0, l.rho_kg_m3, l.vp_km_s);
}
// Extension of the spring now: the load point's displacement minus the top plate's.
double extension(const Simulation& sim) {
    return load_point_displacement(sim.model().params.loading, sim.state().time) * model_vp() -
           sim.state().top_plate_shift;
}
}  // namespace

// The load point's displacement is the integral of load_at's V: constant, ramped and held
// pieces, checked against the closed form of each piece (areas of rectangles and trapezoids).
TEST(Machine, LoadPointDisplacementIntegratesTheSchedule) {
    LoadingParams l;
    l.plate_speed_vp = 1.0;
    EXPECT_EQ(load_point_displacement(l, 7.0), 7.0);  // no schedule: V t
    l.schedule = {{10.0, kInherit, kInherit}, {10.0, 3.0, kInherit}, {5.0, -1.0, kInherit}};
    l.schedule_ramp = 2.0;
    EXPECT_EQ(load_point_displacement(l, 4.0), 4.0);
    // 10 at V = 1, then the ramp 1 -> 3 over 2 (area 4), then 3 for 8 (24), then the ramp
    // 3 -> -1 over 2 (area 2), then -1 for 3 (-3), then -1 for ever.
    EXPECT_DOUBLE_EQ(load_point_displacement(l, 11.0), 10.0 + 1.0 + 0.5 * 1.0 * 1.0);
    EXPECT_DOUBLE_EQ(load_point_displacement(l, 20.0), 10.0 + 4.0 + 24.0);
    EXPECT_DOUBLE_EQ(load_point_displacement(l, 25.0), 38.0 + 2.0 - 3.0);
    EXPECT_DOUBLE_EQ(load_point_displacement(l, 30.0), 37.0 - 5.0);
    // Its derivative is load_at's speed (central difference, exact on a linear piece up to
    // rounding of the 1e-3 step: 1e-12 / 1e-3).
    for (double t : {3.0, 10.7, 15.0, 20.9, 27.0}) {
        const double d =
            (load_point_displacement(l, t + 1e-3) - load_point_displacement(l, t - 1e-3)) / 2e-3;
        EXPECT_NEAR(d, load_at(l, t).plate_speed_vp, 1e-9) << t;
    }
}

// The spring's energy closes the ledger: the small flat fault of
// Ledger.PlatesDoTheWorkTheLedgerBooks (dt 0.1), loaded from rest through a soft spring, with a
// ramped velocity step and a hold (the load point's speed varies: its work is booked at each
// half kick's instant, its displacement integrated exactly). The spring holds about 40 % of
// the energy the drive put in, so a ledger without its 1/2 K e^2, or without the load
// point's work, would be off by tens of percent.
TEST(Machine, SpringEnergyClosesTheLedger) {
    Params p = small_fault();
    const double V = p.loading.plate_speed_vp;
    p.loading.schedule = {
        {150.0, kInherit, kInherit}, {100.0, 4.0 * V, kInherit}, {50.0, 0.0, kInherit}};
    p.loading.schedule_ramp = 10.0;
    const double k = 0.02;  // model units: softer than the two blocks in shear (~0.01 per r0)
    p.loading.machine_stiffness_mpa_per_r0 = stiffness_mpa(p.loading, k);
    Simulation sim(build_two_blocks(p));
    EXPECT_NEAR(sim.model().machine_stiffness / k, 1.0, 1e-12);  // Eq. 92, linear in stress
    double spring_max = 0.0;
    for (int s = 0; s < 3000; ++s) {
        sim.step();
        const double e = extension(sim);
        spring_max = std::max(spring_max, 0.5 * static_cast<double>(sim.model().nx) * k * e * e);
    }
    const Ledger& L = sim.state().ledger;
    std::printf(
        "[measured] machine spring: max energy error %.3g, max spring energy %.3g of "
        "max |W_ext| %.3g\n",
        L.max_energy_error(), spring_max, L.max_abs_W);
    ASSERT_GT(spring_max, 0.1 * L.max_abs_W);  // measured 0.38: the spring matters
    // The bound of Ledger.PlatesDoTheWorkTheLedgerBooks at the same dt (the Verlet quadrature;
    // measured 1.29e-4 there, 7.4e-5 here).
    EXPECT_LT(L.max_energy_error(), 3e-4);
}

// A stiff spring reproduces the prescribed motion: the top plate lags the load point by the
// spring's extension e = (F_bar1.x - M a) / K, the quasi-static F/K plus at most as much again
// in ringing (the plate's sqrt(K/M) lies above every lattice frequency, <= sqrt(6), so the
// block's force changes slowly for it and a change of force F excites at most F/K of
// oscillation). The run differs from the prescribed one by linear response to that lag: by
// O(1/K), so a four times stiffer spring brings the fault slip four times closer (the bound
// allows [3, 5]: the O(1/K^2) remainder). Measured at K = 50 and 200 (model units, 3.1 and
// 12.5 million MPa/r0): lag 4.7e-4 and 1.16e-4 r0, slip 6.12 r0 off by 1.28e-3 and 3.26e-4 r0.
TEST(Machine, StiffSpringApproachesThePrescribedMotion) {
    const Params rigid = schedule_fault(DtPolicy::fixed);
    Simulation a(build_two_blocks(rigid));
    std::vector<double> slip;
    for (int s = 0; s < 3000; ++s) {
        a.step();
        slip.push_back(a.state().ledger.fault_slip);
    }
    ASSERT_GT(slip.back(), 1.0);  // the fault slid
    double off[2] = {0.0, 0.0};
    const double ks[2] = {50.0, 200.0};
    for (int c = 0; c < 2; ++c) {
        Params p = rigid;
        p.loading.machine_stiffness_mpa_per_r0 = stiffness_mpa(p.loading, ks[c]);
        Simulation b(build_two_blocks(p));
        double lag = 0.0, force = 0.0;
        for (std::size_t s = 0; s < slip.size(); ++s) {
            b.step();
            lag = std::max(lag, std::abs(extension(b)));
            // the plates' mean shear (F_bar1.x and -F_bar2.x agree but for the blocks' inertia)
            force = std::max(force, std::abs(b.observables().plate_shear));
            off[c] = std::max(off[c], std::abs(b.state().ledger.fault_slip - slip[s]));
        }
        std::printf("[measured] K %g: plate lag %.3g r0 (F/K %.3g), fault slip off by %.3g r0\n",
                    ks[c], lag, force / ks[c], off[c]);
        EXPECT_GT(lag, 0.0);
        EXPECT_LT(lag, 2.0 * force / ks[c]);
    }
    EXPECT_GT(off[0] / off[1], 3.0);
    EXPECT_LT(off[0] / off[1], 5.0);
}
