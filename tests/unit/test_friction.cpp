// Friction methods (docs/MODEL.md, "Friction"): the Coulomb law at the end of each half step,
// bouncing pairs, coupled clusters, QP optimality, cundall -> lsm, and the energy ledger with
// friction on. Every tolerance says where it comes from.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <random>

#include "lsm/contacts.hpp"
#include "lsm/friction.hpp"
#include "lsm/sparse_spd.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

// Drives a friction method through half steps with prescribed external accelerations, the
// way the stepper does (v_free = v + h a_ext; v_end = v_free + h c sum(+-f t)).
struct Harness {
    Model m;
    State s;
    Workspace ws;
    std::unique_ptr<FrictionSolver> solver;
    FrictionPairs scratch;
    FrictionOutput out;
    std::vector<double> vfx, vfz, resp, vsx, vsz;

    Harness(FrictionMethod method, std::vector<double> x, std::vector<double> z,
            std::vector<ParticleKind> kind, double mu = 0.8, double ks = 1.0) {
        Params p;
        p.material.mu = mu;
        p.material.viscosity = 0.0;
        p.loading.plate_speed_vp = 0.0;
        p.friction.method = method;
        p.friction.cundall.ks = ks;
        const std::size_t n = x.size();
        Scene sc = build_custom(p, 0.0, std::move(x), std::move(z), std::move(kind), {},
                                std::vector<std::uint8_t>(n, 1));
        m = std::move(sc.model);
        s = std::move(sc.state);
        solver = make_friction_solver(m);
        update_contacts(m, s, ws);
        align_pair_memory(ws.contacts, s.pairs, scratch);
        vfx.assign(n, 0.0);
        vfz.assign(n, 0.0);
        resp.assign(n, 0.0);
        for (std::size_t q = 0; q < n; ++q) resp[q] = m.kind[q] == ParticleKind::free ? 1.0 : 0.0;
    }
    // One half step of length h with external accelerations (ax, az) on free particles.
    void half_step(double h, const std::vector<double>& ax, const std::vector<double>& az) {
        vsx = s.vx;
        vsz = s.vz;
        for (std::size_t q = 0; q < vfx.size(); ++q) {
            vfx[q] = s.vx[q] + h * resp[q] * ax[q];
            vfz[q] = s.vz[q] + h * resp[q] * az[q];
        }
        HalfStep hs;
        hs.h = h;
        hs.vx_start = vsx.data();
        hs.vz_start = vsz.data();
        hs.vx_free = vfx.data();
        hs.vz_free = vfz.data();
        hs.response = resp.data();
        solver->solve(m, ws.contacts, hs, s.pairs, s.friction, out);
        s.vx = vfx;
        s.vz = vfz;
        for (std::size_t k = 0; k < ws.contacts.size(); ++k) {
            const Contact& c = ws.contacts[k];
            s.vx[static_cast<std::size_t>(c.i)] +=
                h * resp[static_cast<std::size_t>(c.i)] * out.f[k] * c.tx;
            s.vz[static_cast<std::size_t>(c.i)] +=
                h * resp[static_cast<std::size_t>(c.i)] * out.f[k] * c.tz;
            s.vx[static_cast<std::size_t>(c.j)] -=
                h * resp[static_cast<std::size_t>(c.j)] * out.f[k] * c.tx;
            s.vz[static_cast<std::size_t>(c.j)] -=
                h * resp[static_cast<std::size_t>(c.j)] * out.f[k] * c.tz;
        }
    }
    double slip(std::size_t k) const {
        const Contact& c = ws.contacts[k];
        const auto i = static_cast<std::size_t>(c.i), j = static_cast<std::size_t>(c.j);
        return (s.vx[i] - s.vx[j]) * c.tx + (s.vz[i] - s.vz[j]) * c.tz;
    }
};

// A free particle 1 resting on an immovable particle 0 (a plate particle: infinite mass to
// friction), overlapping by 0.01 r0: a_d = mu k/M * 0.01 (Eq. 10). The contact tangent is
// along x (up to sign), so an x acceleration of particle 1 is a pure tangential load.
Harness pressed_pair(FrictionMethod method, double ks = 1.0) {
    return Harness(method, {0.0, 0.0}, {0.0, 0.99},
                   {ParticleKind::bottom_plate, ParticleKind::free}, 0.8, ks);
}

}  // namespace

TEST(Coulomb, StaticBelowDynamicAboveTransitionInTheCrossingStep) {
    Harness H = pressed_pair(FrictionMethod::lsm);
    ASSERT_EQ(H.ws.contacts.size(), 1u);
    const double ad = H.ws.contacts[0].a_dyn;
    EXPECT_NEAR(ad, 0.8 * 0.01, 1e-15);
    const double h = 0.05;
    // Load ramps from 0 to 2 a_d over 400 half steps: it crosses a_d at half step 200.
    const int crossing = 200;
    int first_sliding = -1;
    double max_static_slip = 0.0;
    for (int k = 1; k <= 400; ++k) {
        const double load = 2.0 * ad * k / 400.0;
        const double w_before = H.slip(0);
        H.half_step(h, {0.0, load}, {0.0, 0.0});
        const double w = H.slip(0);
        if (load <= ad) {
            // Below mu N: the pair holds. |w| stays at round-off (1e-12 is the bound;
            // the solver's slip tolerance is 1e-13).
            max_static_slip = std::max(max_static_slip, std::abs(w));
        } else {
            if (first_sliding < 0) first_sliding = k;
            // Above mu N: slides with exactly the dynamic deceleration, slip rate
            // dw/dt = load - a_d (relative to the immovable particle): exact to round-off.
            EXPECT_NEAR(std::abs(w - w_before), h * (load - ad), 1e-15) << "half step " << k;
        }
    }
    EXPECT_LT(max_static_slip, 1e-12);
    EXPECT_EQ(first_sliding, crossing + 1);
    EXPECT_EQ(H.s.friction.unconverged, 0);
}

TEST(Coulomb, BouncingPairMatchesSubSteppedTrueCoulomb) {
    // Slip +w0 opposed by an external acceleration 3 a_d the other way: the slip reverses
    // inside the half step and keeps sliding. Reference: the true law dw/dt = a - a_d sgn(w)
    // integrated with 10^6 sub-steps (error ~ a_d h / 10^6 per crossing: < 1e-11).
    for (double w0 : {1e-4, 3e-4}) {
        Harness H = pressed_pair(FrictionMethod::lsm);
        const Contact& c = H.ws.contacts[0];
        const double ad = c.a_dyn, h = 0.05;
        // Put particle 1's velocity so that w = w0 (w = (v_i - v_j).t, i = 0 the plate).
        const double sgn_i = (c.i == 1) ? 1.0 : -1.0;  // w in terms of particle 1's velocity
        H.s.vx[1] = sgn_i * w0 / c.tx;
        const double a_tan = -3.0 * ad * (w0 > 0 ? 1 : -1);  // along +w direction
        H.half_step(h, {0.0, sgn_i * a_tan / c.tx}, {0.0, 0.0});
        double w = w0;
        const int N = 1000000;
        for (int k = 0; k < N; ++k) {
            const double fr = w > 0 ? -ad : (w < 0 ? ad : 0.0);
            w += (h / N) * (a_tan + fr);
        }
        EXPECT_NEAR(H.slip(0), w, 1e-11) << "w0 " << w0;
        EXPECT_EQ(static_cast<PairState>(H.s.pairs.state[0]), PairState::bouncing);
        EXPECT_EQ(H.s.friction.bouncing_pairs, 1);
    }
}

namespace {
// A compressed, jittered patch of unbonded free particles (with an immovable base row): many
// pairs sharing particles, the coupled problem of the gouge.
Harness random_cluster(FrictionMethod method, std::mt19937_64& rng, int nx = 5, int nrows = 4) {
    std::uniform_real_distribution<double> jit(-0.02, 0.02);
    std::vector<double> x, z;
    std::vector<ParticleKind> kind;
    const double a = 0.97;  // spacing below r0: every neighbour pair touches
    for (int r = 0; r < nrows; ++r)
        for (int c = 0; c < nx; ++c) {
            x.push_back(a * (c + 0.5 * (r % 2)) + jit(rng));
            z.push_back(a * std::sqrt(3.0) / 2.0 * r + jit(rng));
            kind.push_back(r == 0 ? ParticleKind::bottom_plate : ParticleKind::free);
        }
    return Harness(method, x, z, kind);
}

// QP optimality of one solve (docs/MODEL.md, "Friction") from the end slips: |f| <= a_d; free pairs
// end static; pairs on the bound oppose their end slip. Both slip conditions hold to the solver's
// slip tolerance (1e-13) plus round-off of evaluating w (1e-16 * the ~1e3 terms): 1e-12. A pair on
// the bound with zero slip (degenerate) may show either sign at round-off level.
struct Kkt {
    double slip = 0.0, sign = 0.0, bound = 0.0;
};
Kkt kkt(const Harness& H) {
    Kkt r;
    for (std::size_t k = 0; k < H.ws.contacts.size(); ++k) {
        const double ad = H.ws.contacts[k].a_dyn, f = H.out.f[k], w = H.slip(k);
        r.bound = std::max(r.bound, std::abs(f) - ad);
        if (std::abs(f) < ad * (1 - 1e-12))
            r.slip = std::max(r.slip, std::abs(w));
        else
            r.sign = std::max(r.sign, (f > 0 ? 1.0 : -1.0) * w);  // slip along f: wrong
    }
    return r;
}
}  // namespace

TEST(Coupled, LsmHoldsAllStaticConstraintsWhereIterativeFails) {
    // Random loads near the capacity on a 20-particle cluster (about 40 pairs). lsm must
    // satisfy every constraint together in every trial; the per-pair iterative method must
    // be seen to oscillate between states or to miss the constraints (paper, Appendix).
    std::mt19937_64 rng(11);
    std::int64_t it_osc = 0, it_unconv = 0;
    double it_worst_slip = 0.0;
    for (int trial = 0; trial < 40; ++trial) {
        std::mt19937_64 r1(rng()), r2 = r1;
        Harness L = random_cluster(FrictionMethod::lsm, r1);
        Harness I = random_cluster(FrictionMethod::iterative, r2);
        std::normal_distribution<double> g(0.0, 0.006);
        std::vector<double> ax(L.vfx.size()), az(L.vfx.size());
        for (std::size_t q = 0; q < ax.size(); ++q) {
            ax[q] = g(rng);
            az[q] = g(rng);
        }
        L.half_step(0.05, ax, az);
        I.half_step(0.05, ax, az);
        const Kkt kl = kkt(L);
        // Slip tolerance of the solver (1e-13) plus round-off of the end-slip evaluation.
        EXPECT_LT(kl.slip, 1e-12) << "trial " << trial;
        EXPECT_LT(kl.sign, 1e-12) << "trial " << trial;
        EXPECT_LE(kl.bound, 1e-18) << "trial " << trial;
        it_worst_slip = std::max(it_worst_slip, kkt(I).slip);
        it_osc += I.s.friction.oscillations;
        it_unconv += I.s.friction.unconverged;
        EXPECT_EQ(L.s.friction.unconverged, 0)
            << "newton " << L.s.friction.newton_iterations << " pgs " << L.s.friction.pgs_rescues
            << " pairs " << L.ws.contacts.size() << " fact " << L.s.friction.factorizations;
    }
    std::printf(
        "[measured] iterative on 40 clusters: %lld state flips, %lld unconverged, "
        "worst static slip %.3g\n",
        static_cast<long long>(it_osc), static_cast<long long>(it_unconv), it_worst_slip);
    EXPECT_TRUE(it_osc > 0 || it_unconv > 0 || it_worst_slip > 1e-6);
}

TEST(Coupled, KktHoldsForEveryLsmSolveAndBeatsDenseReference) {
    // Clusters at rest (w0 = 0: no bouncing, so one half step is exactly the QP) with random
    // loads. KKT conditions must hold for every solve. Independent check: projected
    // Gauss-Seidel on the dense G (10^4 sweeps) is feasible, so the optimum lsm claims must
    // have an objective no larger; and for the optimum f* and any feasible f,
    //   |G(f - f*)|^2 <= 2 lambda_max (q(f) - q(f*)),
    // so the end slips may differ by at most sqrt(2 lambda_max (q_ref - q_lsm)) (lambda_max
    // bounded by Gershgorin). End slips are unique even where G is singular.
    std::mt19937_64 rng(5);
    for (int trial = 0; trial < 30; ++trial) {
        std::mt19937_64 r1(rng());
        Harness L = random_cluster(FrictionMethod::lsm, r1, 6, 5);
        std::normal_distribution<double> g(0.0, 0.01);
        std::vector<double> ax(L.vfx.size()), az(L.vfx.size());
        for (std::size_t q = 0; q < ax.size(); ++q) {
            ax[q] = g(rng);
            az[q] = g(rng);
        }
        const double h = 0.05;
        L.half_step(h, ax, az);
        const Kkt kl = kkt(L);
        EXPECT_LT(kl.slip, 1e-12);
        EXPECT_LT(kl.sign, 1e-12);
        EXPECT_LE(kl.bound, 1e-18);

        // Dense reference.
        const auto& C = L.ws.contacts;
        const std::size_t n = C.size();
        std::vector<double> G(n * n, 0.0), wf(n), f(n, 0.0);
        for (std::size_t p = 0; p < n; ++p) {
            for (std::size_t q = 0; q < n; ++q) {
                double v = 0.0;
                for (std::int32_t k : {C[p].i, C[p].j})
                    for (std::int32_t l : {C[q].i, C[q].j})
                        if (k == l && L.resp[static_cast<std::size_t>(k)] > 0) {
                            const double sp = k == C[p].i ? 1 : -1, sq = l == C[q].i ? 1 : -1;
                            v += h * sp * sq * (C[p].tx * C[q].tx + C[p].tz * C[q].tz);
                        }
                G[p * n + q] = v;
            }
            const auto i = static_cast<std::size_t>(C[p].i), j = static_cast<std::size_t>(C[p].j);
            wf[p] = h * ((L.resp[i] * ax[i] - L.resp[j] * ax[j]) * C[p].tx +
                         (L.resp[i] * az[i] - L.resp[j] * az[j]) * C[p].tz);
        }
        for (int sweep = 0; sweep < 10000; ++sweep)
            for (std::size_t p = 0; p < n; ++p) {
                if (G[p * n + p] <= 0.0) continue;  // two immovable particles: no friction
                double w = wf[p];
                for (std::size_t q = 0; q < n; ++q) w += G[p * n + q] * f[q];
                f[p] = std::clamp(f[p] - w / G[p * n + p], -C[p].a_dyn, C[p].a_dyn);
            }
        auto objective = [&](const std::vector<double>& x) {
            double o = 0.0;
            for (std::size_t p = 0; p < n; ++p) {
                double gx = 0.0;
                for (std::size_t q = 0; q < n; ++q) gx += G[p * n + q] * x[q];
                o += 0.5 * x[p] * gx + wf[p] * x[p];
            }
            return o;
        };
        double lambda_max = 0.0;
        for (std::size_t p = 0; p < n; ++p) {
            double row = 0.0;
            for (std::size_t q = 0; q < n; ++q) row += std::abs(G[p * n + q]);
            lambda_max = std::max(lambda_max, row);
        }
        const double q_ref = objective(f), q_lsm = objective(L.out.f);
        EXPECT_LE(q_lsm, q_ref + 1e-12 * std::abs(q_ref)) << "trial " << trial;
        // Objective round-off (1e-12 relative, as above) enters the bound too.
        const double dq = std::max(0.0, q_ref - q_lsm) + 1e-12 * std::abs(q_ref);
        const double wbound = std::sqrt(2.0 * lambda_max * dq) + 1e-12;
        for (std::size_t p = 0; p < n; ++p) {
            double w = wf[p];
            for (std::size_t q = 0; q < n; ++q) w += G[p * n + q] * f[q];
            EXPECT_NEAR(L.slip(p), w, wbound) << "trial " << trial << " pair " << p;
        }
    }
}

TEST(Cundall, ApproachesLsmAsShearStiffnessGrows) {
    // A constant tangential load of half the capacity from rest: lsm holds the pair exactly;
    // cundall's spring oscillates with slip-rate amplitude ~ a / sqrt(K_s / M), so the slip
    // it lets through falls like K_s^-1/2 (E8's trend). Half step within Eq. 38 for c = 0.2.
    std::vector<double> worst;
    for (double ks : {1.0, 10.0, 100.0}) {
        Harness H = pressed_pair(FrictionMethod::cundall, ks);
        const double ad = H.ws.contacts[0].a_dyn;
        const double h = 0.5 * cundall_max_half_step(ks, 0.2);
        double wmax = 0.0;
        for (int k = 0; k < 4000; ++k) {
            H.half_step(h, {0.0, 0.5 * ad}, {0.0, 0.0});
            wmax = std::max(wmax, std::abs(H.slip(0)));
        }
        EXPECT_EQ(H.s.friction.cundall_dt_violations, 0);
        worst.push_back(wmax);
    }
    Harness L = pressed_pair(FrictionMethod::lsm);
    double lsm_max = 0.0;
    for (int k = 0; k < 400; ++k) {
        L.half_step(0.05, {0.0, 0.5 * L.ws.contacts[0].a_dyn}, {0.0, 0.0});
        lsm_max = std::max(lsm_max, std::abs(L.slip(0)));
    }
    std::printf("[measured] static slip: cundall K_s=1 %.3g, 10 %.3g, 100 %.3g; lsm %.3g\n",
                worst[0], worst[1], worst[2], lsm_max);
    EXPECT_GT(worst[0], worst[1]);
    EXPECT_GT(worst[1], worst[2]);
    // sqrt(10) per decade, +-30% for the discrete-time phase of the oscillation.
    EXPECT_NEAR(worst[0] / worst[2], 10.0, 3.0);
    EXPECT_LT(lsm_max, 1e-12);
}

TEST(CundallBound, HalfStepAboveEq38IsCounted) {
    Harness H = pressed_pair(FrictionMethod::cundall, 100.0);
    const double hmax = cundall_max_half_step(100.0, 0.2);  // 2 c sqrt(M / (2 K_s)) = 0.0283
    EXPECT_NEAR(hmax, 2 * 0.2 * std::sqrt(1.0 / 200.0), 1e-15);
    H.half_step(0.9 * hmax, {0.0, 0.0}, {0.0, 0.0});
    EXPECT_EQ(H.s.friction.cundall_dt_violations, 0);
    H.half_step(1.1 * hmax, {0.0, 0.0}, {0.0, 0.0});
    EXPECT_EQ(H.s.friction.cundall_dt_violations, 1);
}

TEST(FrictionLedger, FlatFaultWithLsmBalancesEnergyThroughSlips) {
    // A small flat fault driven fast enough to slip several times in a short run: the ledger
    // including E_h must balance to < 1e-3 (E1's criterion), heat must be positive with
    // eps_h < 1e-4 (E1), and no solve may need the fallback.
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 8;
    p.material.r_break.block = kUnbreakable;
    p.loading.plate_speed_vp = 0.003;
    p.friction.method = FrictionMethod::lsm;
    p.time.dt = 0.1;
    Simulation sim(build_two_blocks(p));
    double mu_max = 0.0, mu_min_after_peak = 1e9;
    for (int k = 0; k < 30000; ++k) {
        sim.step();
        mu_max = std::max(mu_max, sim.observables().mu_f);
        if (mu_max > 1.0) mu_min_after_peak = std::min(mu_min_after_peak, sim.observables().mu_f);
    }
    const Ledger& L = sim.state().ledger;
    const FrictionCounters& c = sim.state().friction;
    const double eps_h = std::abs(L.E_h_neg / (L.E_h - L.E_h_neg));
    std::printf(
        "[measured] small fault lsm: max energy error %.3g, E_h %.4g, E_th %.4g, eps_h %.3g, "
        "mu_f max %.3f min after peak %.3f, solves %lld, newton max %lld, unconverged %lld\n",
        L.max_energy_error(), L.E_h, L.E_th, eps_h, mu_max, mu_min_after_peak,
        static_cast<long long>(c.solves), static_cast<long long>(c.newton_max),
        static_cast<long long>(c.unconverged));
    EXPECT_LT(L.max_energy_error(), 1e-3);  // E1's criterion
    // ... and twice what the code achieves (measured 1.43e-5: the Verlet potential-energy
    // quadrature), so that a heat booked 0.1 % wrong (imbalance 5.9e-4) fails.
    EXPECT_LT(L.max_energy_error(), 3e-5);
    EXPECT_GT(L.E_h, 0.0);
    EXPECT_LT(eps_h, 1e-4);  // E1's criterion; measured 3.1e-8, bound 3x that:
    EXPECT_LT(eps_h, 1e-7);
    EXPECT_EQ(c.unconverged, 0);
    EXPECT_LT(c.max_slip_residual, 1e-12);
    EXPECT_LT(mu_min_after_peak, 0.8 * mu_max);  // at least one stress drop: it slipped
    // The per-particle heat (snapshots) adds up to E_h (to summation round-off).
    double per_particle = 0.0;
    for (double q : sim.state().heat) per_particle += q;
    EXPECT_NEAR(per_particle, L.E_h, 1e-12 * L.E_h);
}

namespace {

// A sparse symmetric matrix in the friction solve's storage: both triangles, CSC, rows sorted
// in each column. Graph Laplacian of an m x m grid with random diagonals (one per 7 nodes) and
// a random renumbering (contact lists are unordered), plus `shift` on the diagonal.
struct SparseSym {
    int n = 0;
    std::vector<int> ap, ai;
    std::vector<double> ax;
};

SparseSym grid_laplacian(int m, double shift, std::uint32_t seed, std::uint32_t value_seed = 0) {
    std::mt19937 rng(seed);
    std::vector<int> label(static_cast<std::size_t>(m * m));
    for (std::size_t k = 0; k < label.size(); ++k) label[k] = static_cast<int>(k);
    std::shuffle(label.begin(), label.end(), rng);
    rng.seed(seed + value_seed);  // the pattern depends on `seed` only, the values on both
    std::uniform_real_distribution<double> w(0.5, 2.0);
    std::vector<std::vector<std::pair<int, double>>> col(label.size());
    auto edge = [&](int a, int b) {
        const double v = w(rng);
        const int i = label[static_cast<std::size_t>(a)], j = label[static_cast<std::size_t>(b)];
        col[static_cast<std::size_t>(i)].push_back({j, -v});
        col[static_cast<std::size_t>(j)].push_back({i, -v});
        col[static_cast<std::size_t>(i)].push_back({i, v});
        col[static_cast<std::size_t>(j)].push_back({j, v});
    };
    for (int r = 0; r < m; ++r)
        for (int c = 0; c < m; ++c) {
            if (c + 1 < m) edge(r * m + c, r * m + c + 1);
            if (r + 1 < m) edge(r * m + c, (r + 1) * m + c);
            if (r + 1 < m && c + 1 < m && (r * m + c) % 7 == 0)
                edge(r * m + c, (r + 1) * m + c + 1);
        }
    SparseSym a;
    a.n = m * m;
    a.ap.push_back(0);
    for (int c = 0; c < a.n; ++c) {
        auto& v = col[static_cast<std::size_t>(c)];
        v.push_back({c, shift});
        std::sort(v.begin(), v.end(),
                  [](const auto& x, const auto& y) { return x.first < y.first; });
        for (std::size_t k = 0; k < v.size();) {  // merge duplicates (the diagonal sums)
            double sum = 0.0;
            std::size_t e = k;
            for (; e < v.size() && v[e].first == v[k].first; ++e) sum += v[e].second;
            a.ai.push_back(v[k].first);
            a.ax.push_back(sum);
            k = e;
        }
        a.ap.push_back(static_cast<int>(a.ai.size()));
    }
    return a;
}

double relative_residual(const SparseSym& a, const std::vector<double>& x,
                         const std::vector<double>& b) {
    std::vector<double> r = b;
    for (int c = 0; c < a.n; ++c)
        for (int q = a.ap[static_cast<std::size_t>(c)]; q < a.ap[static_cast<std::size_t>(c) + 1];
             ++q)
            r[static_cast<std::size_t>(a.ai[static_cast<std::size_t>(q)])] -=
                a.ax[static_cast<std::size_t>(q)] * x[static_cast<std::size_t>(c)];
    double rn = 0.0, bn = 0.0;
    for (std::size_t k = 0; k < r.size(); ++k) {
        rn = std::max(rn, std::abs(r[k]));
        bn = std::max(bn, std::abs(b[k]));
    }
    return rn / bn;
}

}  // namespace

// The LDL' of the lsm solve's large components (AMD ordering, SuiteSparse's LDL) against the
// matrix itself and against KLU's pivoted LU, on one pattern with two sets of values (the
// second reuses the first's analysis). A
// backward-stable direct solve leaves a residual of order n * eps * |A||x| / |b|; with
// |A||x| ~ 10 |b| here that is ~1e-12 at n = 900 (tolerance 1e-11). The two solutions agree to
// cond(A) * residual: the shift 0.1 bounds cond(A) by ~16 / 0.1 = 160, so 1e-9.
TEST(SparseSpd, LdlSolvesLikeKluOnAReusedPattern) {
    for (const std::uint32_t seed : {1u, 2u}) {
        SparseSym a = grid_laplacian(30, 0.1, seed);
        SparseLdl ldl;
        Klu klu;
        klu.analyze(a.n, a.ap, a.ai);
        std::mt19937 rng(seed + 10);
        std::uniform_real_distribution<double> u(-1.0, 1.0);
        for (int round = 0; round < 2; ++round) {  // second round: new values, same analysis
            if (round == 1) a = grid_laplacian(30, 0.1, seed, 100);  // same pattern, new values
            std::vector<double> b(static_cast<std::size_t>(a.n));
            for (double& v : b) v = u(rng);
            ASSERT_TRUE(ldl.factor(a.n, a.ap, a.ai, a.ax));
            EXPECT_EQ(ldl.analyses(), 1);  // the pattern of round 0 is kept in round 1
            std::vector<double> x = b;
            ldl.solve(x);
            EXPECT_LT(relative_residual(a, x, b), 1e-11);
            FrictionCounters cnt;
            ASSERT_TRUE(klu.factor(a.ax, cnt));
            std::vector<double> y = b;
            klu.solve(y);
            double dmax = 0.0, xmax = 0.0;
            for (std::size_t k = 0; k < x.size(); ++k) {
                dmax = std::max(dmax, std::abs(x[k] - y[k]));
                xmax = std::max(xmax, std::abs(x[k]));
            }
            EXPECT_LT(dmax / xmax, 1e-9);
        }
    }
}

// The dense factor of the small components takes its order as a template argument for 2-8
// pairs (sparse_spd.hpp, detail::with_order). Components of every size up to kDenseMax are
// factored somewhere in a run, and the State digest is promised to be the same whichever path
// a size takes, so both paths must give the same bits: the fixed-order factor and solve
// against the runtime-order ones on random SPD matrices (B B' + k I) of orders 1-12. Bits, not
// a tolerance: the two run the same operations in the same order.
TEST(SparseSpd, SmallCholeskyGivesTheSameBitsAtAFixedAndARuntimeOrder) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (int k = 1; k <= 12; ++k) {
        const auto uk = static_cast<std::size_t>(k);
        std::vector<double> b(uk * uk), a(uk * uk, 0.0), x(uk);
        for (double& v : b) v = u(rng);
        for (double& v : x) v = u(rng);
        for (std::size_t i = 0; i < uk; ++i)
            for (std::size_t j = 0; j < uk; ++j) {
                double sum = i == j ? static_cast<double>(k) : 0.0;
                for (std::size_t q = 0; q < uk; ++q) sum += b[i * uk + q] * b[j * uk + q];
                a[j * uk + i] = sum;  // column major
            }
        std::vector<double> fixed = a, runtime = a;
        ASSERT_TRUE(small_cholesky(fixed.data(), k));
        ASSERT_TRUE(detail::small_cholesky_of<0>(runtime.data(), uk));
        std::vector<double> x_fixed = x, x_runtime = x;
        small_cholesky_solve(fixed.data(), k, x_fixed.data());
        detail::small_cholesky_solve_of<0>(runtime.data(), uk, x_runtime.data());
        for (std::size_t q = 0; q < uk; ++q) {
            // the lower triangle is the factor (the upper one is left as it was)
            for (std::size_t i = q; i < uk; ++i)
                EXPECT_EQ(std::bit_cast<std::uint64_t>(fixed[q * uk + i]),
                          std::bit_cast<std::uint64_t>(runtime[q * uk + i]))
                    << "order " << k << ", entry (" << i << ", " << q << ")";
            EXPECT_EQ(std::bit_cast<std::uint64_t>(x_fixed[q]),
                      std::bit_cast<std::uint64_t>(x_runtime[q]))
                << "order " << k << ", solution entry " << q;
        }
        // And it is a factor: a backward-stable Cholesky solve leaves a residual of order
        // k eps |A| |x|; here A's entries are below ~2k and |x| below 1 (A >= k I), so
        // ~k^2 eps ~ 3e-14 at k = 12, under the bound 1e-12 k by a factor of 30 or more.
        std::vector<double> r = x;
        for (std::size_t i = 0; i < uk; ++i) {
            double v = 0.0;
            for (std::size_t j = 0; j < uk; ++j) v += a[j * uk + i] * x_fixed[j];
            r[i] -= v;
        }
        for (std::size_t i = 0; i < uk; ++i) EXPECT_LT(std::abs(r[i]), 1e-12 * k) << k;
    }
}

// A singular PSD matrix (a graph Laplacian: constants are its null space) has a zero pivot in
// exact arithmetic; the factor must report it (min D <= 1e-13 max D) so that the friction solve
// falls back to KLU instead of dividing by rounding noise.
TEST(SparseSpd, LdlReportsASingularMatrix) {
    SparseSym a = grid_laplacian(12, 0.0, 3);
    SparseLdl ldl;
    EXPECT_FALSE(ldl.factor(a.n, a.ap, a.ai, a.ax));
    SparseSym b = grid_laplacian(12, 1e-3, 3);  // the same graph, shifted: regular
    EXPECT_TRUE(ldl.factor(b.n, b.ap, b.ai, b.ax));
}

namespace {

// Each particle's pairs, ascending, with their signs (the CSR of PairGraph) from pi and pj.
void fill_adjacency(PairGraph& g) {
    g.first.assign(static_cast<std::size_t>(g.particles) + 1, 0);
    for (std::size_t p = 0; p < g.pi.size(); ++p) {
        ++g.first[static_cast<std::size_t>(g.pi[p]) + 1];
        ++g.first[static_cast<std::size_t>(g.pj[p]) + 1];
    }
    for (std::size_t k = 0; k + 1 < g.first.size(); ++k) g.first[k + 1] += g.first[k];
    std::vector<int> fill(g.first.begin(), g.first.end() - 1);
    g.adj.resize(2 * g.pi.size());
    g.adj_sign.resize(2 * g.pi.size());
    for (int p = 0; p < g.pairs; ++p)
        for (const auto& [k, s] : {std::pair{g.pi[static_cast<std::size_t>(p)], 1.0},
                                   std::pair{g.pj[static_cast<std::size_t>(p)], -1.0}}) {
            const auto q = static_cast<std::size_t>(fill[static_cast<std::size_t>(k)]++);
            g.adj[q] = p;
            g.adj_sign[q] = s;
        }
}

// Pairs between neighbours of an m x m grid of particles (right, up, and every 7th diagonal),
// numbered in random order as contact lists are, with random unit tangents and responses; one
// particle in 9 immovable to friction (c = 0, a plate's), which must decouple its pairs.
PairGraph grid_pairs(int m, std::uint32_t seed) {
    std::mt19937 rng(seed);
    std::vector<std::pair<int, int>> ends;
    for (int r = 0; r < m; ++r)
        for (int c = 0; c < m; ++c) {
            if (c + 1 < m) ends.push_back({r * m + c, r * m + c + 1});
            if (r + 1 < m) ends.push_back({r * m + c, (r + 1) * m + c});
            if (r + 1 < m && c + 1 < m && (r * m + c) % 7 == 0)
                ends.push_back({r * m + c, (r + 1) * m + c + 1});
        }
    std::shuffle(ends.begin(), ends.end(), rng);
    PairGraph g;
    g.pairs = static_cast<int>(ends.size());
    g.particles = m * m;
    g.h = 0.05;
    std::uniform_real_distribution<double> angle(0.0, 6.283185307179586), resp(0.5, 1.0);
    g.c.resize(static_cast<std::size_t>(g.particles));
    for (std::size_t k = 0; k < g.c.size(); ++k) g.c[k] = k % 9 == 4 ? 0.0 : resp(rng);
    for (const auto& [i, j] : ends) {
        g.pi.push_back(i);
        g.pj.push_back(j);
        const double a = angle(rng);
        g.tx.push_back(std::cos(a));
        g.tz.push_back(std::sin(a));
    }
    fill_adjacency(g);
    return g;
}

// G from its definition (friction.hpp): column p is the end-slip change of every pair when
// pair p alone pushes with f = 1 (+t on its first particle, -t on its second, times h c).
std::vector<double> dense_coupling(const PairGraph& g) {
    const auto n = static_cast<std::size_t>(g.pairs);
    std::vector<double> a(n * n, 0.0);
    for (std::size_t p = 0; p < n; ++p) {
        std::vector<double> dvx(g.c.size(), 0.0), dvz(g.c.size(), 0.0);
        const auto i = static_cast<std::size_t>(g.pi[p]), j = static_cast<std::size_t>(g.pj[p]);
        dvx[i] += g.h * g.c[i] * g.tx[p];
        dvz[i] += g.h * g.c[i] * g.tz[p];
        dvx[j] -= g.h * g.c[j] * g.tx[p];
        dvz[j] -= g.h * g.c[j] * g.tz[p];
        for (std::size_t r = 0; r < n; ++r) {
            const auto ri = static_cast<std::size_t>(g.pi[r]),
                       rj = static_cast<std::size_t>(g.pj[r]);
            a[p * n + r] = (dvx[ri] - dvx[rj]) * g.tx[r] + (dvz[ri] - dvz[rj]) * g.tz[r];
        }
    }
    return a;
}

// Two free sets of n pairs, f0 (each pair free with probability 0.45) and f1 (f0 with 30 pairs
// flipped), and a right side b in [-1, 1]^n, all drawn from one generator seeded with `seed`.
struct FlippedFreeSets {
    std::vector<std::uint8_t> f0, f1;
    std::vector<double> b;
};
FlippedFreeSets flipped_free_sets(std::size_t n, std::uint32_t seed) {
    FlippedFreeSets s;
    std::mt19937 rng(seed);
    std::bernoulli_distribution coin(0.45);
    s.f0.resize(n);
    for (auto& v : s.f0) v = coin(rng) ? 1 : 0;
    s.f1 = s.f0;
    std::uniform_int_distribution<std::size_t> pick(0, n - 1);
    for (int k = 0; k < 30; ++k) {
        const std::size_t r = pick(rng);
        s.f1[r] = s.f1[r] ? 0 : 1;
    }
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    s.b.resize(n);
    for (double& v : s.b) v = u(rng);
    return s;
}

// max over the rows free in `f` of |((A_FF + shift I) x - b)_r| / max |b_r|, A dense n x n.
double free_rows_residual(const std::vector<double>& a, const std::vector<std::uint8_t>& f,
                          const std::vector<double>& x, const std::vector<double>& b,
                          double shift) {
    const std::size_t n = f.size();
    double rn = 0.0, bn = 0.0;
    for (std::size_t r = 0; r < n; ++r) {
        if (!f[r]) continue;
        double v = shift * x[r];
        for (std::size_t p = 0; p < n; ++p)
            if (f[p]) v += a[p * n + r] * x[p];
        rn = std::max(rn, std::abs(v - b[r]));
        bn = std::max(bn, std::abs(b[r]));
    }
    return rn / bn;
}

}  // namespace

// The graph's entries are G's: the diagonal and every coupled entry equal the matrix built
// from G's definition to rounding (a few ulps of h c), and every entry the graph does not
// visit is zero (pairs at an immovable particle do not couple through it).
TEST(SparseSpd, PairGraphGivesTheEntriesOfG) {
    const PairGraph g = grid_pairs(12, 5);
    const auto n = static_cast<std::size_t>(g.pairs);
    const std::vector<double> a = dense_coupling(g);
    std::vector<double> seen(n * n, 0.0);
    std::vector<std::uint8_t> visited(n * n, 0);
    for (int p = 0; p < g.pairs; ++p) {
        const auto up = static_cast<std::size_t>(p);
        EXPECT_NEAR(g.diagonal(p), a[up * n + up], 1e-15);
        g.for_each_coupled(p, [&](int r, double v) {
            const auto ur = static_cast<std::size_t>(r);
            EXPECT_EQ(visited[up * n + ur], 0) << "visited twice";
            visited[up * n + ur] = 1;
            seen[up * n + ur] = v;
        });
    }
    for (std::size_t p = 0; p < n; ++p)
        for (std::size_t r = 0; r < n; ++r) {
            if (r == p) continue;
            if (visited[p * n + r])
                EXPECT_NEAR(seen[p * n + r], a[p * n + r], 1e-15) << p << " " << r;
            else
                EXPECT_EQ(a[p * n + r], 0.0) << p << " " << r;
        }
}

// The Newton matrix factored by the components of its free pairs (BlockSpd): on a free set
// whose components run from single pairs to more than kDenseMax (dense and sparse LDL' blocks),
// the solve leaves the residual of a direct solve against G_FF + shift I (n * eps * |A||x| /
// |b| with |A||x| ~ 10 |b|: ~1e-12 at n ~ 1,000; tolerance 1e-11). A factor brought to that
// free set from another one (30 pairs flipped: components dissolved and formed again, the
// others kept) solves it bit for bit as the fresh one: what lets a Newton step keep the factors
// of unchanged components.
TEST(SparseSpd, BlocksSolveTheFreeRowsAndKeptBlocksGiveTheSameBits) {
    const PairGraph g = grid_pairs(30, 9);
    const auto n = static_cast<std::size_t>(g.pairs);
    const double shift = 1e-3;
    const auto [f0, f1, b] = flipped_free_sets(n, 11);

    BlockSpd fresh;
    fresh.begin_solve(g, nullptr);
    FrictionCounters c1;
    ASSERT_TRUE(fresh.factor(
        g, [&](int p) { return f1[static_cast<std::size_t>(p)] != 0; }, nullptr, 0, shift, c1));
    std::vector<int> all;
    fresh.for_each_block([&](int blk) { all.push_back(blk); });
    std::vector<double> x = b;
    fresh.solve_all(all, x);
    // Residual of (G_FF + shift I) x_F = b_F; the other rows untouched.
    for (std::size_t r = 0; r < n; ++r) {
        if (!f1[r]) {
            EXPECT_EQ(std::bit_cast<std::uint64_t>(x[r]), std::bit_cast<std::uint64_t>(b[r]));
        }
    }
    EXPECT_LT(free_rows_residual(dense_coupling(g), f1, x, b, shift), 1e-11);
    EXPECT_GT(c1.component_sizes[0], 0);                   // single pairs
    EXPECT_GT(c1.largest_component, BlockSpd::kDenseMax);  // and a sparse LDL' block
    EXPECT_GT(c1.component_factorizations_sparse, 0);
    EXPECT_GT(c1.component_factorizations_dense, 0);

    BlockSpd kept;
    kept.begin_solve(g, nullptr);
    FrictionCounters c2;
    ASSERT_TRUE(kept.factor(
        g, [&](int p) { return f0[static_cast<std::size_t>(p)] != 0; }, nullptr, 0, shift, c2));
    ASSERT_TRUE(kept.factor(
        g, [&](int p) { return f1[static_cast<std::size_t>(p)] != 0; }, nullptr, 0, shift, c2));
    EXPECT_GT(c2.components_reused, 0);
    std::vector<int> live;
    kept.for_each_block([&](int blk) { live.push_back(blk); });
    std::vector<double> y = b;
    kept.solve_all(live, y);
    for (std::size_t k = 0; k < n; ++k)
        EXPECT_EQ(std::bit_cast<std::uint64_t>(x[k]), std::bit_cast<std::uint64_t>(y[k])) << k;
}

namespace {

// The graph of the pairs of g that `keep` marks, in their order, and the old -> new map.
PairGraph sub_graph(const PairGraph& g, const std::vector<std::uint8_t>& keep,
                    std::vector<int>& remap) {
    PairGraph s;
    s.particles = g.particles;
    s.h = g.h;
    s.c = g.c;
    remap.assign(static_cast<std::size_t>(g.pairs), -1);
    for (std::size_t p = 0; p < keep.size(); ++p) {
        if (!keep[p]) continue;
        remap[p] = s.pairs++;
        s.pi.push_back(g.pi[p]);
        s.pj.push_back(g.pj[p]);
        s.tx.push_back(g.tx[p]);
        s.tz.push_back(g.tz[p]);
    }
    fill_adjacency(s);
    return s;
}

}  // namespace

// Components carried from one solve to the next (begin_solve with the old -> new pair map):
// after 5 % of the pairs are gone and the values changed (h halved), the carried factor solves
// the new free set bit for bit as a fresh factorization of the new graph does (a carried
// component holds exactly the pairs a fresh search finds, in the same order).
TEST(SparseSpd, CarriedComponentsGiveTheBitsOfAFreshFactor) {
    const PairGraph g = grid_pairs(30, 21);
    const auto n = static_cast<std::size_t>(g.pairs);
    std::mt19937 rng(23);
    std::bernoulli_distribution coin(0.4), gone(0.05);
    std::vector<std::uint8_t> free0(n), keep(n);
    for (auto& v : free0) v = coin(rng) ? 1 : 0;
    for (auto& v : keep) v = gone(rng) ? 0 : 1;
    std::vector<int> remap;
    PairGraph h = sub_graph(g, keep, remap);
    h.h = 0.5 * g.h;  // new values of G
    std::vector<std::uint8_t> free1(static_cast<std::size_t>(h.pairs));
    for (std::size_t p = 0; p < n; ++p)
        if (remap[p] >= 0) free1[static_cast<std::size_t>(remap[p])] = free0[p];
    const auto is_free = [&](int p) { return free1[static_cast<std::size_t>(p)] != 0; };
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::vector<double> b(static_cast<std::size_t>(h.pairs));
    for (double& v : b) v = u(rng);
    const double shift = 1e-3;

    BlockSpd fresh;
    fresh.begin_solve(h, nullptr);
    FrictionCounters c1;
    ASSERT_TRUE(fresh.factor(h, is_free, nullptr, 0, shift, c1));
    std::vector<int> all;
    fresh.for_each_block([&](int blk) { all.push_back(blk); });
    std::vector<double> x = b;
    fresh.solve_all(all, x);

    BlockSpd carried;
    carried.begin_solve(g, nullptr);
    FrictionCounters c0;
    ASSERT_TRUE(carried.factor(
        g, [&](int p) { return free0[static_cast<std::size_t>(p)] != 0; }, nullptr, 0, shift, c0));
    carried.begin_solve(h, &remap);
    FrictionCounters c2;
    ASSERT_TRUE(carried.factor(h, is_free, nullptr, 0, shift, c2));
    std::vector<int> live;
    carried.for_each_block([&](int blk) { live.push_back(blk); });
    EXPECT_EQ(live.size(), all.size());
    std::vector<double> y = b;
    carried.solve_all(live, y);
    for (std::size_t k = 0; k < y.size(); ++k)
        EXPECT_EQ(std::bit_cast<std::uint64_t>(x[k]), std::bit_cast<std::uint64_t>(y[k])) << k;
    // All were factored again (new values) ...
    EXPECT_EQ(c2.component_factorizations_dense + c2.component_factorizations_sparse,
              c1.component_factorizations_dense + c1.component_factorizations_sparse);
    EXPECT_GT(c1.component_factorizations_sparse, 0);  // a sparse LDL' block among them
}

// The factor of K (PairGraph::unit_factor: every movable particle with the one response d, so
// G = h d K) solves G: the Newton matrix G_FF + h d shift I to the residual of a direct solve
// (the tolerance of BlocksSolveTheFreeRowsAndKeptBlocksGiveTheSameBits, whose bound it shares).
// A factor kept from the last solve (begin_solve's keep_factors: the same K, another free set
// with 30 pairs flipped) solves the new free set bit for bit as a fresh factor, and the State's
// counters are those of the fresh factor: a resumed run, which has nothing to keep, counts the
// same.
TEST(SparseSpd, UnitFactorSolvesGAndAKeptFactorGivesAFreshFactorsBitsAndCounts) {
    PairGraph g = grid_pairs(30, 31);
    const double d = 0.8125;  // the implicit half's damping, say
    for (double& c : g.c) c = c == 0.0 ? 0.0 : d;
    g.unit_factor = true;
    g.factor_scale = g.h * d;
    const auto n = static_cast<std::size_t>(g.pairs);
    const double shift = 1e-3;  // in K's units: G's shift is h d times it
    const auto [f0, f1, b] = flipped_free_sets(n, 37);
    const auto free1 = [&](int p) { return f1[static_cast<std::size_t>(p)] != 0; };

    BlockSpd fresh;
    fresh.begin_solve(g, nullptr);
    FrictionCounters c1;
    ASSERT_TRUE(fresh.factor(g, free1, nullptr, 0, shift, c1));
    std::vector<int> all;
    fresh.for_each_block([&](int blk) { all.push_back(blk); });
    std::vector<double> x = b;
    fresh.solve_all(all, x);
    // G itself, from its definition, with G's shift
    EXPECT_LT(free_rows_residual(dense_coupling(g), f1, x, b, g.factor_scale * shift), 1e-11);
    EXPECT_GT(c1.component_factorizations_sparse, 0);  // a sparse LDL' block among them

    BlockSpd kept;
    kept.begin_solve(g, nullptr);
    FrictionCounters c0;
    ASSERT_TRUE(kept.factor(
        g, [&](int p) { return f0[static_cast<std::size_t>(p)] != 0; }, nullptr, 0, shift, c0));
    kept.begin_solve(g, nullptr, /*keep_factors=*/true);
    FrictionCounters c2;
    ASSERT_TRUE(kept.factor(g, free1, nullptr, 0, shift, c2));
    EXPECT_GT(kept.kept_total(), 0);
    std::vector<int> live;
    kept.for_each_block([&](int blk) { live.push_back(blk); });
    EXPECT_EQ(live.size(), all.size());
    std::vector<double> y = b;
    kept.solve_all(live, y);
    for (std::size_t k = 0; k < n; ++k)
        EXPECT_EQ(std::bit_cast<std::uint64_t>(x[k]), std::bit_cast<std::uint64_t>(y[k])) << k;
    EXPECT_EQ(c2.component_factorizations_dense, c1.component_factorizations_dense);
    EXPECT_EQ(c2.component_factorizations_sparse, c1.component_factorizations_sparse);
    EXPECT_EQ(c2.components_reused, c1.components_reused);
    EXPECT_EQ(c2.largest_component, c1.largest_component);
    for (int k = 0; k < FrictionCounters::kComponentBins; ++k)
        EXPECT_EQ(c2.component_sizes[k], c1.component_sizes[k]) << k;
}
