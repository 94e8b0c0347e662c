// The step limit (lsm/stability.hpp) against the theory of the triangular lattice and against
// the integrator itself. Every tolerance says where it comes from.
//
// Theory used below. A bond of the law of Eq. 6 (k = M = r0 = 1) along a = r e has the
// stiffness H(a) = e e' + (1 - 1/r) (I - e e'). For a lattice strained homogeneously, the
// dynamical matrix at wave vector q is D(q) = sum over the three bond directions a_b of
// 2 (1 - cos q.a_b) H(a_b), and the top of the spectrum of the infinite lattice is
// max_q lambda_max(D(q)). At the zone-boundary point M with q.a1 = q.a2 = pi, q.a3 = 0
// (a1 = (1, 0), a2 = (1/2, sqrt3/2), a3 = a2 - a1) D = 4 (H(a1) + H(a2)); unstrained this is
// 4 (e1 e1' + e2 e2'), eigenvalues 4 (1 +- cos 60 deg) = 6 and 2: omega_max = sqrt(6)
// (docs/MODEL.md, "Units and interactions"). M is a stationary point of D(q) for any strain (every
// sin(q.a_b) vanishes there), and a scan of the whole zone (241 x 241 points) finds nothing higher
// for the strains used here: compression along z turns a2 towards a1, so 1 + cos(angle) grows,
// while its shortening softens the bond across (1 - 1/r < 0). Isotropic compression would only
// soften (omega_max falls); the plates compress uniaxially (x is periodic), and the top frequency
// rises.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "lsm/contacts.hpp"
#include "lsm/digest.hpp"
#include "lsm/stability.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

struct Sym2 {
    double xx, xz, zz;
    double max_eigenvalue() const {
        const double m = 0.5 * (xx + zz), d = 0.5 * (xx - zz);
        return m + std::sqrt(d * d + xz * xz);
    }
};

// H(a) of the bond law (header comment), k = r0 = 1.
Sym2 bond_stiffness(double ax, double az) {
    const double r = std::hypot(ax, az), ex = ax / r, ez = az / r, t = 1.0 - 1.0 / r;
    return {ex * ex + t * ez * ez, (1.0 - t) * ex * ez, ez * ez + t * ex * ex};
}

// Top of the spectrum of the infinite lattice strained by z -> (1 + ezz) z (M point).
double infinite_lattice_lambda_max(double ezz) {
    const Sym2 h1 = bond_stiffness(1.0, 0.0);
    const Sym2 h2 = bond_stiffness(0.5, 0.5 * std::sqrt(3.0) * (1.0 + ezz));
    return 4.0 * Sym2{h1.xx + h2.xx, h1.xz + h2.xz, h1.zz + h2.zz}.max_eigenvalue();
}

// The flat fault's lattice, frictionless and inviscid, plates at rest.
Params lattice_params(int nx, int block_rows) {
    Params p;
    p.geometry.nx = nx;
    p.geometry.block_rows = block_rows;
    p.material.mu = 0.0;
    p.material.viscosity = 0.0;
    p.material.r_break.block = kUnbreakable;
    p.loading.plate_speed_vp = 0.0;
    return p;
}

// Rayleigh quotient u'Ku / u'u of the trial vector: the M-point mode of the strained infinite
// lattice (phase pi along a1 and a2, 0 along a3, polarised along the top eigenvector of
// H(a1) + H(a2)) under the envelope sin(pi row / (rows - 1)), which vanishes on the plate rows
// (admissible: plates have no horizontal freedom). K is summed here from the bond law over
// the lattice's intact bonds and touching unbonded pairs, independently of the estimator. Any
// admissible vector's Rayleigh quotient is a lower bound of the largest eigenvalue.
double trial_rayleigh_quotient(const Model& m, const State& s, double ezz) {
    const Sym2 h1 = bond_stiffness(1.0, 0.0);
    const Sym2 h2 = bond_stiffness(0.5, 0.5 * std::sqrt(3.0) * (1.0 + ezz));
    const Sym2 h{h1.xx + h2.xx, h1.xz + h2.xz, h1.zz + h2.zz};
    const double lam = h.max_eigenvalue();
    double px = h.xz, pz = lam - h.xx;  // eigenvector of [[xx, xz], [xz, zz]]
    if (std::abs(px) + std::abs(pz) == 0.0) px = 1.0;
    const auto n = static_cast<std::size_t>(m.n);
    std::vector<double> ux(n), uz(n);
    for (std::size_t p = 0; p < n; ++p) {
        const int row = static_cast<int>(p) / m.nx, col = static_cast<int>(p) % m.nx;
        const int i = col - row / 2;  // lattice coordinates: R = i a1 + row a2
        const double sign = ((i + row) % 2 + 2) % 2 == 0 ? 1.0 : -1.0;
        const double env = std::sin(std::acos(-1.0) * row / (m.nrows - 1));
        ux[p] = sign * env * px;
        uz[p] = sign * env * pz;
    }
    double uku = 0.0, uu = 0.0;
    auto pair = [&](std::size_t i, std::size_t j) {
        const Sym2 k = bond_stiffness(min_image(m, s.x[i] - s.x[j]), s.z[i] - s.z[j]);
        const double dx = ux[i] - ux[j], dz = uz[i] - uz[j];
        uku += k.xx * dx * dx + 2.0 * k.xz * dx * dz + k.zz * dz * dz;
    };
    for (std::size_t b = 0; b < m.bonds.size(); ++b)
        pair(static_cast<std::size_t>(m.bonds[b].i), static_cast<std::size_t>(m.bonds[b].j));
    Workspace ws;
    update_contacts(m, s, ws);
    for (const Contact& c : ws.contacts)
        pair(static_cast<std::size_t>(c.i), static_cast<std::size_t>(c.j));
    for (std::size_t p = 0; p < n; ++p) uu += ux[p] * ux[p] + uz[p] * uz[p];
    return uku / uu;
}

}  // namespace

TEST(StepLimit, UnstrainedLatticeGivesTwoOverRootSix) {
    // 64 x (2 x 32), the flat fault's lattice. Bounds on omega_max^2, both rigorous:
    //  - at most 6: unstrained, every pair stiffness is positive semi-definite, so the finite
    //    lattice (the infinite one restricted to the slab, less the bonds beyond the plates,
    //    plates rigid) has a Rayleigh quotient no larger than the infinite lattice's sup, 6;
    //  - at least 3 (1 + cos(pi / N)), N = 64 rows: rows moving bodily along z (plates
    //    included) form a free-free chain whose neighbours are coupled by 2 inclined bonds of
    //    zz stiffness 3/4 each; its modes are exact eigenvectors of the lattice (at q_x = 0,
    //    x and z decouple), the highest 3 (1 + cos(pi / N)). The faces of the fault touch at
    //    r0 and couple the blocks like bonds (checked: 2 nx touching pairs).
    // Lanczos Ritz values lie inside the spectrum: only round-off (1e-12) can pass the upper.
    const Params p = lattice_params(64, 32);
    const Scene sc = build_two_blocks(p);
    const StabilityEstimate e = estimate_stability(sc.model, sc.state);
    const double w2 = e.omega_max * e.omega_max;
    const double N = 64;
    std::printf("[measured] unstrained 64 x 64: omega_max^2 %.9f, 2/omega_max %.7f, %d steps\n", w2,
                e.dt_limit, e.iterations);
    EXPECT_EQ(e.contacts, 2 * 64);
    EXPECT_LE(w2, 6.0 + 1e-12);
    EXPECT_GE(w2, 3.0 * (1.0 + std::cos(std::acos(-1.0) / N)));
    EXPECT_GE(e.dt_limit, kLatticeDtLimit - 1e-12);  // 2/sqrt(6) from below, within 3e-4:
    EXPECT_LE(e.dt_limit, 2.0 / std::sqrt(3.0 * (1.0 + std::cos(std::acos(-1.0) / N))));
    EXPECT_LT(e.change, 1e-6);
    // The trial M-point mode gives a second lower bound (the envelope costs ~ (pi/N)^2).
    EXPECT_GE(w2, trial_rayleigh_quotient(sc.model, sc.state, 0.0));
}

TEST(StepLimit, CompressedLatticeIsStifferByTheBondLaw) {
    // Uniaxial compression ezz = -0.03 (the plates' loading mode, x periodic). Predicted top of
    // the spectrum, infinite lattice: 4 lambda_max(H(a1) + H(a2)) = 6.02383 (header comment):
    // 0.40 % above 6 (2/omega_max 0.81498 instead of 0.81650). Bounds for the finite lattice:
    //  - at most the prediction: the pairs that change are a2, a3 (shortened: 1 - 1/r < 0
    //    across, so H is indefinite), but the finite lattice lacks only bonds beyond the rigid
    //    plates, whose part on a plate moving along z is H_zz > 0: removing them lowers the
    //    Rayleigh quotient still; the fault's faces are compressed into contact (same H);
    //  - at least the Rayleigh quotient of the trial M-point mode (trial_rayleigh_quotient).
    // And the rise from the unstrained lattice must be the predicted 0.0238 up to the
    // finite-size deficits, each at most (prediction - trial quotient) of its strain.
    const double ezz = -0.03;
    const Params p = lattice_params(64, 32);
    const Scene sc = build_two_blocks(p);
    const State strained = strained_state(sc.model, sc.state, 0.0, ezz, 0.0);
    const StabilityEstimate e0 = estimate_stability(sc.model, sc.state);
    const StabilityEstimate e = estimate_stability(sc.model, strained);
    const double w2 = e.omega_max * e.omega_max, w2_0 = e0.omega_max * e0.omega_max;
    const double predicted = infinite_lattice_lambda_max(ezz);
    const double trial = trial_rayleigh_quotient(sc.model, strained, ezz);
    const double trial0 = trial_rayleigh_quotient(sc.model, sc.state, 0.0);
    std::printf(
        "[measured] ezz %.2f: omega_max^2 %.7f (infinite lattice %.7f, trial %.7f), "
        "rise %.7f (predicted %.7f), 2/omega_max %.7f\n",
        ezz, w2, predicted, trial, w2 - w2_0, predicted - 6.0, e.dt_limit);
    EXPECT_NEAR(predicted, 6.02383, 5e-6);  // the closed form, as quoted above
    EXPECT_LE(w2, predicted + 1e-12);
    EXPECT_GE(w2, trial);
    EXPECT_GT(trial, 6.0);  // the compressed lattice is provably stiffer than 2/sqrt(6) allows
    const double deficit = (predicted - trial) + (6.0 - trial0);
    EXPECT_NEAR(w2 - w2_0, predicted - 6.0, deficit);
    EXPECT_LT(e.dt_limit, kLatticeDtLimit);
}

TEST(StepLimit, VerletBlowsUpJustAboveTheMeasuredLimitAndNotJustBelow) {
    // The integrator itself: the flat fault's lattice held compressed (ezz = -0.03) by plates
    // loaded with the force its two inclined bonds exert on each plate particle in the affine
    // state, F_n = 2 k (r0 - r) e_z (the exact bond law, not the linear C11 |ezz| r0: 1 %
    // apart at this strain), so that the state is in equilibrium; frictionless, inviscid, from
    // small random velocities. Below the limit every mode keeps velocity Verlet's modified
    // energy 1/2 v^2 + 1/2 w^2 x^2 (1 - (w dt/2)^2) >= 1/2 v^2, which starts as 1/2 v0^2: the
    // kinetic energy never exceeds its start (up to the geometric nonlinearity at strains
    // ~1e-3: a factor 2 is far above it). Above, a mode of w dt / 2 = 1 + d is multiplied by
    // ~ -(1 + 2 sqrt(2 d)) per step: 1.09 at 0.1 % above, 1e6 in energy within 100 steps of
    // whatever seed round-off gives it. The unstrained limit, 0.2 % higher, would call both
    // steps stable.
    const double ezz = -0.03;
    Params p = lattice_params(64, 32);
    p.limits.max_energy_error = 1e300;  // judged here by the kinetic energy
    p.limits.max_speed = 1e300;
    p.time.policy = DtPolicy::fixed;
    const double az = 0.5 * std::sqrt(3.0) * (1.0 + ezz), r = std::hypot(0.5, az);
    const double fn = 2.0 * (1.0 - r) * az / r;
    // sigma_n for F_n: Eq. 92 is linear in sigma_n.
    p.loading.sigma_n_mpa = fn / normal_force_from_mpa(1.0, p.loading.rho_kg_m3, p.loading.vp_km_s);
    const Scene base = build_two_blocks(p);
    const State strained = strained_state(base.model, base.state, 0.0, ezz, 0.0);
    const double limit = estimate_stability(base.model, strained).dt_limit;
    const double unstrained_limit = estimate_stability(base.model, base.state).dt_limit;
    EXPECT_GT(unstrained_limit, 1.001 * limit);
    auto growth = [&](double dt) {  // max E_ke over the run / E_ke at the start
        Params q = p;
        q.time.dt = dt;
        Scene sc = build_two_blocks(q);
        sc.state = strained_state(sc.model, sc.state, 0.0, ezz, 0.0);
        std::uint64_t x = 12345;
        double e0 = 0.0;
        for (std::size_t i = 0; i < sc.state.vx.size(); ++i) {
            if (sc.model.kind[i] != ParticleKind::free) continue;
            x = x * 6364136223846793005ull + 1442695040888963407ull;
            sc.state.vx[i] = 1e-4 * (static_cast<double>(x >> 11) * 0x1.0p-53 - 0.5);
            x = x * 6364136223846793005ull + 1442695040888963407ull;
            sc.state.vz[i] = 1e-4 * (static_cast<double>(x >> 11) * 0x1.0p-53 - 0.5);
            e0 += 0.5 * (sc.state.vx[i] * sc.state.vx[i] + sc.state.vz[i] * sc.state.vz[i]);
        }
        sc.state.dt.next = dt;
        Simulation sim(std::move(sc));
        double worst = 0.0;
        for (int k = 0; k < 1500 && worst < 1e6; ++k) {
            sim.step();
            worst = std::max(worst, sim.observables().E_ke / e0);
        }
        return worst;
    };
    const double below = growth(0.999 * limit), above = growth(1.001 * limit);
    std::printf("[measured] limit %.7f: max E_ke / E_ke(0) %.3g at 0.999 x, %.3g at 1.001 x\n",
                limit, below, above);
    EXPECT_LT(below, 2.0);
    EXPECT_GE(above, 1e6);
}

TEST(StepLimit, DeterministicAndReadOnly) {
    // Same bits twice; the State is not touched (its digest before and after).
    Params p = lattice_params(32, 12);
    p.friction.method = FrictionMethod::lsm;
    p.material.mu = 0.8;
    const Scene sc = build_two_blocks(p);
    const State s = strained_state(sc.model, sc.state, 0.0, -0.01, 0.02);
    const std::string before = state_digest(s);
    const StabilityEstimate a = estimate_stability(sc.model, s);
    const StabilityEstimate b = estimate_stability(sc.model, s);
    EXPECT_EQ(a.omega_max, b.omega_max);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(state_digest(s), before);
    // Shear (exz 0.02) turns a bond towards another as well: stiffer than compression alone.
    const StabilityEstimate c =
        estimate_stability(sc.model, strained_state(sc.model, sc.state, 0.0, -0.01, 0.0));
    EXPECT_GT(a.omega_max, c.omega_max);
}

TEST(StepLimit, CundallShearSpringAddsStiffness) {
    // cundall's K_s acts along the tangent t of every touching pair. The unit vector moving
    // the pair's two particles by +t/sqrt2 and -t/sqrt2 has the Rayleigh quotient 2 K_s from
    // that spring, plus the particles' bonds (psd up to the compression's 1 - 1/r ~ -0.01 each)
    // and other pairs (psd): omega_max^2 >= 2 K_s - 0.1 > K_s = 100, far above the lattice's 6.
    Params p = lattice_params(16, 6);
    p.material.mu = 0.8;
    p.friction.method = FrictionMethod::cundall;
    p.friction.cundall.ks = 100.0;
    const Scene sc = build_two_blocks(p);
    const State s = strained_state(sc.model, sc.state, 0.0, -0.01, 0.0);
    const StabilityEstimate e = estimate_stability(sc.model, s);
    EXPECT_GT(e.contacts, 0);
    EXPECT_GT(e.omega_max * e.omega_max, 100.0);
}
