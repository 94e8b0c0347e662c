// Geometry builder for grains, gouge and rough faults (docs/MODEL.md, "Grains, gouge and rough
// faults"; paper "Grains and particles", Figs. 1, 13-16), and a short gouge run. Every tolerance
// says where it comes from.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <map>
#include <set>
#include <vector>

#include "lsm/forces.hpp"
#include "lsm/lattice.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

// The paper's gouge set-up (Fig. 13) at a quarter of the width: 64 x (2 x 12 + 24) particles.
Params gouge_params(std::int64_t seed = 1) {
    Params p;
    p.geometry.nx = 64;
    p.geometry.block_rows = 12;
    p.geometry.seed = seed;
    p.geometry.gouge.rows = 24;
    p.material.mu = 0.42;
    p.material.r_break.block = kUnbreakable;
    p.material.r_break.grain = 1.5;
    p.material.r_break.between_grains = 1.04;
    p.material.r_break.gouge_block = 1.04;
    p.loading.sigma_n_mpa = 150.0;
    p.friction.method = FrictionMethod::lsm;
    p.time.dt = 0.1;
    return p;
}

constexpr int kShapeSize[kGrainShapes] = {3, 4, 7, 10, 1};
// Bonds between the sites of each shape: a triangle 3, a diamond 5 (two triangles sharing an
// edge), a hexagon 12 (6 spokes + 6 rim), an elongated hexagon 19 (two hexagons sharing 5).
constexpr int kShapeBonds[kGrainShapes] = {3, 5, 12, 19, 0};

std::vector<std::vector<std::int32_t>> members(const Model& m) {
    std::vector<std::vector<std::int32_t>> out(m.grains.size());
    for (std::int32_t p = 0; p < m.n; ++p)
        if (m.grain[static_cast<std::size_t>(p)] >= 0)
            out[static_cast<std::size_t>(m.grain[static_cast<std::size_t>(p)])].push_back(p);
    return out;
}

}  // namespace

TEST(Gouge, GrainsHaveTheirShapesParticleCountsAndBondClasses) {
    const Scene sc = build_two_blocks(gouge_params());
    const Model& m = sc.model;
    ASSERT_GT(m.grains.size(), 100u);
    const auto grains = members(m);
    std::vector<int> inner_bonds(m.grains.size(), 0);
    for (const Bond& b : m.bonds) {
        const auto i = static_cast<std::size_t>(b.i), j = static_cast<std::size_t>(b.j);
        const bool gi = m.region[i] == Region::gouge, gj = m.region[j] == Region::gouge;
        // Each bond carries the class of what it joins (docs/MODEL.md, "Units and interactions").
        if (gi && gj && m.grain[i] == m.grain[j]) {
            EXPECT_EQ(b.break_class, kBondGrain);
            ++inner_bonds[static_cast<std::size_t>(m.grain[i])];
        } else if (gi && gj) {
            EXPECT_EQ(b.break_class, kBondBetweenGrains);
        } else if (gi || gj) {
            EXPECT_EQ(b.break_class, kBondGougeBlock);
        } else {
            EXPECT_EQ(b.break_class, kBondBlock);
            EXPECT_EQ(m.region[i], m.region[j]) << "a bond across the blocks";
        }
    }
    for (std::size_t g = 0; g < grains.size(); ++g) {
        const int shape = static_cast<int>(m.grains[g].shape);
        EXPECT_EQ(static_cast<int>(grains[g].size()), kShapeSize[shape]) << "grain " << g;
        // The sites of a grain are the shape's sites: exactly its lattice bonds join them
        // (a wrong site would lose or gain neighbours).
        EXPECT_EQ(inner_bonds[g], kShapeBonds[shape]) << "grain " << g;
        // Lattice neighbours: every inner bond has length r0 at rest.
    }
    for (const Bond& b : m.bonds) {
        double dx = min_image(m, sc.state.x[static_cast<std::size_t>(b.j)] -
                                     sc.state.x[static_cast<std::size_t>(b.i)]);
        const double dz =
            sc.state.z[static_cast<std::size_t>(b.j)] - sc.state.z[static_cast<std::size_t>(b.i)];
        EXPECT_NEAR(std::hypot(dx, dz), 1.0, 1e-12);  // rest length r0, to round-off
    }
}

TEST(Gouge, TilingCoversTheLayerWithoutOverlaps) {
    for (std::int64_t seed : {1, 2, 3}) {
        const Scene sc = build_two_blocks(gouge_params(seed));
        const Model& m = sc.model;
        // The flat layer is exactly rows [block_rows, block_rows + gouge.rows).
        std::int64_t gouge_sites = 0, covered = 0;
        for (std::int32_t p = 0; p < m.n; ++p) {
            const int row = p / m.nx;
            const bool in = row >= 12 && row < 36;
            EXPECT_EQ(m.region[static_cast<std::size_t>(p)] == Region::gouge, in) << p;
            EXPECT_EQ(m.grain[static_cast<std::size_t>(p)] >= 0, in) << p;
            gouge_sites += in ? 1 : 0;
        }
        // Each site holds one grain index; if two grains had claimed a site, the shapes' sizes
        // would add up to more than the sites.
        for (const Grain& g : m.grains) covered += kShapeSize[static_cast<int>(g.shape)];
        EXPECT_EQ(covered, gouge_sites) << "seed " << seed;
        EXPECT_EQ(gouge_sites, 64 * 24);
    }
}

TEST(Gouge, GrainCountsFollowTheRequestedSizeDistribution) {
    // The tiling keeps each shape's count at its quota (weight fraction x grains), so the
    // counts must match the requested distribution at least as well as a random sample of as
    // many grains would: Pearson's chi-square (3 degrees of freedom) below 16.27, its 0.999
    // quantile. A wrong distribution (weights ignored, or by area instead of by number) lands
    // far above it at these sizes (~900 grains at 128 x 24).
    auto chi_square = [](const Params& p) {
        const Scene sc = build_two_blocks(p);
        const double w[4] = {p.geometry.gouge.weight_triangle, p.geometry.gouge.weight_diamond,
                             p.geometry.gouge.weight_hexagon,
                             p.geometry.gouge.weight_elongated_hexagon};
        double count[4] = {0, 0, 0, 0}, n = 0, wsum = w[0] + w[1] + w[2] + w[3];
        for (const Grain& g : sc.model.grains)
            if (g.shape != GrainShape::single) {
                ++count[static_cast<int>(g.shape)];
                ++n;
            }
        double chi2 = 0.0;
        for (int s = 0; s < 4; ++s) {
            const double expected = n * w[s] / wsum;
            if (expected > 0) {
                chi2 += (count[s] - expected) * (count[s] - expected) / expected;
            } else {
                EXPECT_EQ(count[s], 0.0) << "a shape of weight 0 was placed";
            }
        }
        return std::pair{chi2, n};
    };
    for (std::int64_t seed : {1, 2, 3, 4}) {
        Params p = gouge_params(seed);
        p.geometry.nx = 128;  // the paper's width
        const auto [chi2, n] = chi_square(p);
        EXPECT_GT(n, 600);
        EXPECT_LT(chi2, 16.27) << "default 1/size weights, seed " << seed;
    }
    Params q = gouge_params(5);
    q.geometry.nx = 128;
    // Equal numbers of each shape (by area, mostly hexagons); and one shape left out.
    q.geometry.gouge.weight_triangle = 1.0;
    q.geometry.gouge.weight_diamond = 1.0;
    q.geometry.gouge.weight_hexagon = 1.0;
    q.geometry.gouge.weight_elongated_hexagon = 1.0;
    const auto [chi2, n] = chi_square(q);
    EXPECT_LT(chi2, 16.27) << "equal weights";
    EXPECT_GT(n, 300);
    q.geometry.gouge.weight_diamond = 0.0;
    const auto [chi2_b, n_b] = chi_square(q);
    EXPECT_LT(chi2_b, 13.82) << "no diamonds (2 degrees of freedom: 13.82 at p = 0.001)";
    EXPECT_GT(n_b, 300);
}

TEST(Gouge, FewSitesAreLeftAsSingles) {
    // Quality of the packing: sites no shape could cover become single-particle grains, which
    // the paper avoids ("single particles interact unrealistically"). The bound guards against
    // a packing that degrades into holes (measured value in docs/VALIDATION.md).
    Params p = gouge_params();
    p.geometry.nx = 128;
    p.geometry.gouge.rows = 32;
    const Model m = build_two_blocks(p).model;
    double singles = 0;
    for (const Grain& g : m.grains)
        if (g.shape == GrainShape::single) ++singles;
    EXPECT_LT(singles / (128 * 32), 0.05);
}

TEST(Gouge, SameSeedSameLatticeBitForBitAnotherSeedAnother) {
    auto build = [](std::int64_t seed, double amplitude) {
        Params p = gouge_params(seed);
        p.geometry.fault.amplitude = amplitude;
        return build_two_blocks(p);
    };
    for (double amplitude : {0.0, 3.0}) {
        const Scene a = build(7, amplitude), b = build(7, amplitude), c = build(8, amplitude);
        EXPECT_EQ(a.model.grain, b.model.grain);
        EXPECT_EQ(a.model.region, b.model.region);
        ASSERT_EQ(a.model.bonds.size(), b.model.bonds.size());
        for (std::size_t k = 0; k < a.model.bonds.size(); ++k) {
            EXPECT_EQ(a.model.bonds[k].i, b.model.bonds[k].i);
            EXPECT_EQ(a.model.bonds[k].j, b.model.bonds[k].j);
            EXPECT_EQ(a.model.bonds[k].break_class, b.model.bonds[k].break_class);
        }
        EXPECT_EQ(a.model.fault_profile_lower, b.model.fault_profile_lower);
        EXPECT_EQ(a.state.x, b.state.x);
        EXPECT_NE(a.model.grain, c.model.grain) << "another seed, the same tiling";
        if (amplitude > 0) {
            EXPECT_NE(a.model.fault_profile_lower, c.model.fault_profile_lower);
        }
    }
}

TEST(RoughFault, ProfileHasTheStatedAmplitudeAndSeparatesTheBlocks) {
    Params p;
    p.geometry.nx = 128;
    p.geometry.block_rows = 24;
    p.geometry.fault.amplitude = 4.0;
    p.geometry.fault.correlation_length = 8.0;
    const Scene sc = build_two_blocks(p);
    const Model& m = sc.model;
    // Peak |h| is the amplitude and the mean is zero (by construction, to round-off).
    double peak = 0, mean = 0;
    for (double h : m.fault_profile_lower) {
        peak = std::max(peak, std::abs(h));
        mean += h / 128.0;
    }
    EXPECT_NEAR(peak, 4.0, 1e-12);
    EXPECT_NEAR(mean, 0.0, 1e-12);
    // Smoothness: neighbouring columns of a Gaussian-correlated profile of length L differ by
    // about amplitude/L; white noise would jump by ~amplitude. Allow 2 amplitude/L.
    for (int c = 0; c < 128; ++c)
        EXPECT_LT(std::abs(m.fault_profile_lower[static_cast<std::size_t>(c)] -
                           m.fault_profile_lower[static_cast<std::size_t>((c + 1) % 128)]),
                  2.0 * 4.0 / 8.0);
    // The fault is rough: the lower block's top row varies by several rows along x.
    std::vector<int> top(128, -1);
    for (std::int32_t q = 0; q < m.n; ++q)
        if (m.region[static_cast<std::size_t>(q)] == Region::lower_block)
            top[static_cast<std::size_t>(q % 128)] =
                std::max(top[static_cast<std::size_t>(q % 128)], q / 128);
    const auto [lo, hi] = std::minmax_element(top.begin(), top.end());
    EXPECT_GE(*hi - *lo, 4);  // 2 x 4 r0 peak to peak is ~9 rows of sqrt(3)/2
    // No bond joins the two blocks; the particles facing the other block are open faces.
    for (const Bond& b : m.bonds)
        EXPECT_EQ(m.region[static_cast<std::size_t>(b.i)], m.region[static_cast<std::size_t>(b.j)]);
    int faces = 0;
    for (auto f : m.open_face) faces += f;
    EXPECT_GT(faces, 2 * 128);  // a rough fault is longer than a flat one (2 x 128 faces)
}

TEST(RoughFault, FlatDefaultIsTheRowBoundary) {
    // amplitude 0 and no gouge: the two-block lattice of Fig. 8, all block bonds of class
    // block, no bond between rows block_rows - 1 and block_rows.
    Params p;
    p.geometry.nx = 16;
    p.geometry.block_rows = 6;
    const Model m = build_two_blocks(p).model;
    // Triangular lattice, periodic x: 3 bonds per site minus the 2 per column the fault and
    // the top edge cut: 3 n - 2 nx (top row has no upward bonds) - 2 nx (fault).
    EXPECT_EQ(static_cast<int>(m.bonds.size()), 3 * m.n - 4 * 16);
    for (std::int32_t q = 0; q < m.n; ++q)
        EXPECT_EQ(m.region[static_cast<std::size_t>(q)],
                  q / 16 < 6 ? Region::lower_block : Region::upper_block);
}

TEST(Gouge, ShortRunConservesEnergyAndBreaksOnlyBreakableClasses) {
    // The paper's classes with grains made unbreakable: only bonds between grains and between
    // gouge and blocks may break. A fast drive (0.02 Vp) and weak bonds between grains (1.01)
    // break some within the run, so the class check is not vacuous.
    Params p = gouge_params();
    p.geometry.nx = 32;
    p.geometry.block_rows = 6;
    p.geometry.gouge.rows = 8;
    p.material.r_break.grain = kUnbreakable;
    p.material.r_break.between_grains = 1.01;
    p.material.r_break.gouge_block = 1.01;
    p.loading.plate_speed_vp = 0.02;
    p.time.dt = 0.1;
    Simulation sim(build_two_blocks(p));
    for (int k = 0; k < 6000; ++k) sim.step();
    const Model& m = sim.model();
    const State& s = sim.state();
    std::map<int, int> broken;
    for (std::size_t b = 0; b < m.bonds.size(); ++b)
        if (s.bond_broken[b]) ++broken[m.bonds[b].break_class];
    EXPECT_EQ(broken[kBondBlock], 0);
    EXPECT_EQ(broken[kBondGrain], 0);
    EXPECT_GT(broken[kBondBetweenGrains] + broken[kBondGougeBlock], 0);
    EXPECT_GT(s.friction.solves, 0) << "broken bonds make unbonded contacts: friction runs";
    EXPECT_EQ(s.friction.unconverged, 0);
    // The issue's bound for a short gouge run: ledger error < 1e-3 (docs/MODEL.md, "Energy
    // ledger"). Breaking bonds book their fracture energy, so the balance closes at the Verlet
    // quadrature level.
    EXPECT_LT(s.ledger.max_energy_error(), 1e-3);
}

TEST(Gouge, JitterShiftsWholeGrainsReproducibly) {
    // Each grain moves rigidly (its inner bonds keep their rest length, to round-off), by at
    // most the jitter along each axis; the same seed moves it the same way.
    Params p = gouge_params(4);
    p.geometry.gouge.jitter = 0.05;
    const Scene a = build_two_blocks(p), b = build_two_blocks(p);
    const Scene flat = build_two_blocks(gouge_params(4));
    EXPECT_EQ(a.state.x, b.state.x);
    EXPECT_EQ(a.state.z, b.state.z);
    const Model& m = a.model;
    std::map<std::int32_t, std::pair<double, double>> shift;
    bool moved = false;
    for (std::size_t q = 0; q < static_cast<std::size_t>(m.n); ++q) {
        const double dx = min_image(m, a.state.x[q] - flat.state.x[q]);
        const double dz = a.state.z[q] - flat.state.z[q];
        if (m.grain[q] < 0) {
            EXPECT_EQ(dx, 0.0);
            EXPECT_EQ(dz, 0.0);
            continue;
        }
        EXPECT_LE(std::abs(dx), 0.05 + 1e-12);
        EXPECT_LE(std::abs(dz), 0.05 + 1e-12);
        moved = moved || dx != 0.0;
        auto [it, fresh] = shift.emplace(m.grain[q], std::pair{dx, dz});
        if (!fresh) {  // the same shift for every particle of the grain
            EXPECT_NEAR(it->second.first, dx, 1e-12);
            EXPECT_NEAR(it->second.second, dz, 1e-12);
        }
    }
    EXPECT_TRUE(moved);
}

// The elastic pass keeps its per-bond arrays in lattice order and sums each particle's bonds
// run by run (workspace.hpp, forces.cpp). Whatever the layout, the result must be Eq. 6 summed
// over the Model's slots in slot order, bit for bit, and E_p the sum in lattice order: checked
// against that plain loop on the gouge (grains make short, irregular runs and degrees 0 to 6),
// with the positions jittered and every third bond broken, periodic wrap included. A bond
// mapped to the wrong position, sign or particle changes some particle's force.
TEST(ElasticForces, LatticeOrderGivesTheSlotOrderSumsBitForBit) {
    Scene sc = build_two_blocks(gouge_params());
    const Model& m = sc.model;
    State& s = sc.state;
    std::uint64_t rng = 12345;
    auto jitter = [&] {  // in [-0.02, 0.02) r0
        rng = rng * 6364136223846793005ULL + 1442695040888963407ULL;
        return (static_cast<double>(rng >> 11) * 0x1.0p-53 - 0.5) * 0.04 * m.r0;
    };
    for (std::size_t q = 0; q < s.x.size(); ++q) {
        s.x[q] += jitter();
        s.z[q] += jitter();
        s.x[q] = s.x[q] < 0.0 ? s.x[q] + m.length_x : s.x[q];  // inside [0, L) as drift keeps it
        s.x[q] = s.x[q] >= m.length_x ? s.x[q] - m.length_x : s.x[q];
    }
    for (std::size_t b = 0; b < m.bonds.size(); b += 3) s.bond_broken[b] = 1;
    // A few particles moved by a tenth of r0 (still inside [0, L)): their bonds' energies are
    // ~100x the others', so that sums of the energies in different orders round differently.
    for (std::size_t q = 50; q + 1 < s.x.size(); q += 97) s.z[q] += 0.1 * m.r0;
    Workspace ws;
    for (auto* v : {&ws.fx, &ws.fz}) v->assign(s.x.size(), 0.0);
    const double ep = compute_elastic_forces(m, s, ws);

    const BondLaw law{m.k, m.r0};
    const double L = m.length_x, half_L = 0.5 * m.length_x;
    std::vector<double> bfx(m.bonds.size()), bfz(m.bonds.size()), be(m.bonds.size());
    for (std::size_t b = 0; b < m.bonds.size(); ++b) {
        const auto i = static_cast<std::size_t>(m.bond_i[b]),
                   j = static_cast<std::size_t>(m.bond_j[b]);
        double dx = s.x[i] - s.x[j];
        dx = dx - (dx > half_L ? L : 0.0) + (dx < -half_L ? L : 0.0);
        const double dz = s.z[i] - s.z[j];
        const double r = std::sqrt(dx * dx + dz * dz);
        const double on = s.bond_broken[b] ? 0.0 : 1.0;
        const double f = on * law.force_along_er(r) / r;
        bfx[b] = f * dx;
        bfz[b] = f * dz;
        be[b] = on * law.energy(r);
    }
    int degree_max = 0, mismatches = 0;
    for (std::int32_t p = 0; p < m.n; ++p) {
        const auto up = static_cast<std::size_t>(p);
        double sx = 0.0, sz = 0.0;
        for (std::int32_t q = m.slot_begin[up]; q < m.slot_begin[up + 1]; ++q) {
            const BondSlot sl = m.slots[static_cast<std::size_t>(q)];
            const double sign = sl.other > p ? 1.0 : -1.0;
            sx += sign * bfx[static_cast<std::size_t>(sl.bond)];
            sz += sign * bfz[static_cast<std::size_t>(sl.bond)];
        }
        degree_max = std::max(degree_max, m.slot_begin[up + 1] - m.slot_begin[up]);
        mismatches +=
            !(std::bit_cast<std::uint64_t>(sx) == std::bit_cast<std::uint64_t>(ws.fx[up]) &&
              std::bit_cast<std::uint64_t>(sz) == std::bit_cast<std::uint64_t>(ws.fz[up]));
    }
    EXPECT_EQ(mismatches, 0);
    EXPECT_EQ(degree_max, 6);  // the lattice's coordination: the test saw full-degree particles
    // E_p (forces.cpp): each run's energies in eight lanes (bond t of the run in lane t mod 8,
    // ascending t), the lanes added pairwise, then the runs' sums by deterministic_sum in run
    // order, bit for bit; and the same energy as the sum in bond order to rounding (a few ulps
    // of the ~1e4 terms' total).
    std::vector<double> be_layout(be.size());
    int moved = 0;
    for (std::size_t b = 0; b < be.size(); ++b) {
        const auto q = static_cast<std::size_t>(ws.bond_pos[b]);
        be_layout[q] = be[b];
        moved += q != b;
    }
    std::vector<double> by_run;
    for (const Workspace::BondRun& run : ws.bond_runs) {
        double acc[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        for (std::int32_t t = 0; t < run.len; ++t)
            acc[t % 8] += be_layout[static_cast<std::size_t>(run.pos + t)];
        by_run.push_back(((acc[0] + acc[1]) + (acc[2] + acc[3])) +
                         ((acc[4] + acc[5]) + (acc[6] + acc[7])));
    }
    Workspace sum_ws;
    const double ep_runs =
        deterministic_sum(sum_ws, static_cast<std::int32_t>(by_run.size()), by_run.data());
    const double ep_layout =
        deterministic_sum(sum_ws, static_cast<std::int32_t>(be.size()), be_layout.data());
    const double ep_bond_order =
        deterministic_sum(sum_ws, static_cast<std::int32_t>(be.size()), be.data());
    EXPECT_EQ(std::bit_cast<std::uint64_t>(ep), std::bit_cast<std::uint64_t>(ep_runs));
    EXPECT_NEAR(ep, ep_bond_order, 1e-12 * std::abs(ep_bond_order));
    // The layout is not the bond order, and with these energies the orders round differently:
    // else the first check could not tell them apart.
    EXPECT_GT(moved, 0);
    EXPECT_NE(std::bit_cast<std::uint64_t>(ep_runs), std::bit_cast<std::uint64_t>(ep_layout));
    EXPECT_NE(std::bit_cast<std::uint64_t>(ep_runs), std::bit_cast<std::uint64_t>(ep_bond_order));
    // Lattice order made runs: far fewer than bonds (else the layout did nothing).
    EXPECT_LT(ws.bond_runs.size() * 4, m.bonds.size());
}

// The bond layout's stripes (workspace.hpp): along the per-bond arrays the first particles'
// stripes never fall, so a thread's stretch of bond positions reads the particles of its own
// stretch of particles (and a row beyond), not the whole lattice as a sort by rank alone did.
// Checked on the gouge: its first half of bond positions has its first particles in the first
// half of the particles but for the stripe the split falls in (1 / kBondStripes of them).
TEST(ElasticForces, BondLayoutKeepsEachStripeOfParticlesTogether) {
    Scene sc = build_two_blocks(gouge_params());
    const Model& m = sc.model;
    Workspace ws;
    for (auto* v : {&ws.fx, &ws.fz}) v->assign(sc.state.x.size(), 0.0);
    compute_elastic_forces(m, sc.state, ws);
    const std::size_t nb = m.bonds.size();
    std::vector<std::int32_t> first_at(nb);
    for (std::size_t b = 0; b < nb; ++b)
        first_at[static_cast<std::size_t>(ws.bond_pos[b])] = m.bond_i[b];
    static_assert(Workspace::kBondStripes >= 16, "else a stripe is a large part of a thread's");
    const auto stripe = [&](std::int32_t i) {
        return static_cast<std::int64_t>(i) * Workspace::kBondStripes / m.n;
    };
    int falls = 0;
    for (std::size_t q = 1; q < nb; ++q) falls += stripe(first_at[q]) < stripe(first_at[q - 1]);
    EXPECT_EQ(falls, 0);
    std::int32_t last_of_first_half = 0;
    for (std::size_t q = 0; q < nb / 2; ++q)
        last_of_first_half = std::max(last_of_first_half, first_at[q]);
    EXPECT_LT(last_of_first_half, m.n / 2 + m.n / Workspace::kBondStripes + 1);
    EXPECT_GT(last_of_first_half, m.n / 2 - m.n / Workspace::kBondStripes - 1);
}
