#include "lsm/forces.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

namespace lsm {

namespace {
// Particles with more bonds than this use the plain CSR gather instead of the padded layout
// (padding every particle to a rare high degree would cost more than it saves).
constexpr int kMaxPaddedDegree = 8;

// Eq. 6 for every bond once, branch-free so the loop vectorises (gathers of x[i], x[j]):
// force on the bond's first particle along e_r = (x_i - x_j)/r, its length, its energy
// (Eq. 1 without V0). With kBreakTest it also counts bonds past their break threshold, so
// that the break test (Eq. 2) is skipped in the steps where none is.
template <bool kBreakTest>
std::int64_t bond_pass(const Model& m, const State& s, Workspace& ws) {
    const BondLaw bond{m.k, m.r0};
    const double* x = s.x.data();
    const double* z = s.z.data();
    const std::int32_t* bi = m.bond_i.data();
    const std::int32_t* bj = m.bond_j.data();
    const double* on = ws.bond_on.data();
    const double* rb = ws.bond_rbreak.data();
    double* bfx = ws.bond_fx.data();
    double* bfz = ws.bond_fz.data();
    double* br = ws.bond_r.data();
    double* be = ws.bond_e.data();
    const auto nb = static_cast<std::int32_t>(m.bonds.size());
    const double L = m.periodic_x ? m.length_x : 0.0;
    const double half_L = m.periodic_x ? 0.5 * m.length_x : std::numeric_limits<double>::infinity();
    std::int64_t over = 0;
    // (one loop with an `if` clause, not the serial/parallel pair of parallel_simd_for: GCC 12
    // does not vectorise a simd reduction through a lambda's reference parameter)
#pragma omp parallel for simd schedule(static) reduction(+ : over) if (parallel : nb >= kParallelMinItems)
    for (std::int32_t b = 0; b < nb; ++b) {
        double dx = x[bi[b]] - x[bj[b]];
        dx = dx - (dx > half_L ? L : 0.0) + (dx < -half_L ? L : 0.0);  // minimum image
        const double dz = z[bi[b]] - z[bj[b]];
        const double r = std::sqrt(dx * dx + dz * dz);
        const double f = on[b] * bond.force_along_er(r) / r;
        bfx[b] = f * dx;
        bfz[b] = f * dz;
        br[b] = r;
        be[b] = on[b] * bond.energy(r);
        if constexpr (kBreakTest) over += !(r <= rb[b]);  // NaN counts: the test decides
    }
    return over;
}

// Per-particle sums over the padded slots, D slots per particle known at compile time so the
// slot loop unrolls and the particle loop runs in SIMD lanes. Each particle adds its bonds
// in slot order, +f for its first-particle bonds, -f (an exact negation) for the others:
// the sums do not depend on the thread count, and Newton's third law holds bit for bit.
template <int D>
void gather_padded(std::int32_t n, const std::int32_t* sb, const double* sg, const double* bfx,
                   const double* bfz, double* fx, double* fz) {
    const auto stride = static_cast<std::size_t>(n);
#pragma omp parallel for simd schedule(static) if (parallel : n >= kParallelMinItems)
    for (std::int32_t p = 0; p < n; ++p) {
        double sx = 0.0, sz = 0.0;
        for (int d = 0; d < D; ++d) {
            const std::size_t q =
                static_cast<std::size_t>(d) * stride + static_cast<std::size_t>(p);
            sx += sg[q] * bfx[sb[q]];
            sz += sg[q] * bfz[sb[q]];
        }
        fx[p] = sx;
        fz[p] = sz;
    }
}

// gather_padded<1> ... gather_padded<kMaxPaddedDegree>, indexed by degree - 1.
template <std::size_t... I>
constexpr auto padded_gathers(std::index_sequence<I...>) {
    return std::array{&gather_padded<static_cast<int>(I) + 1>...};
}
constexpr auto kPaddedGathers =
    padded_gathers(std::make_index_sequence<static_cast<std::size_t>(kMaxPaddedDegree)>{});

// The same sums from the Model's CSR slots, for any degree.
void gather_csr(const Model& m, const double* bfx, const double* bfz, double* fx, double* fz) {
    const BondSlot* slots = m.slots.data();
    const std::int32_t* begin = m.slot_begin.data();
#pragma omp parallel for schedule(static) if (parallel : m.n >= kParallelMinItems)
    for (std::int32_t p = 0; p < m.n; ++p) {
        double sx = 0.0, sz = 0.0;
        for (std::int32_t q = begin[p]; q < begin[p + 1]; ++q) {
            const BondSlot sl = slots[q];
            if (sl.other > p) {  // p is the bond's first particle
                sx += bfx[sl.bond];
                sz += bfz[sl.bond];
            } else {
                sx -= bfx[sl.bond];
                sz -= bfz[sl.bond];
            }
        }
        fx[p] = sx;
        fz[p] = sz;
    }
}

void build_slot_layout(const Model& m, Workspace& ws) {
    const auto n = static_cast<std::size_t>(m.n);
    int degree = 0;
    for (std::size_t p = 0; p < n; ++p)
        degree = std::max(degree, m.slot_begin[p + 1] - m.slot_begin[p]);
    ws.slot_layout_n = m.n;
    ws.slot_degree = degree <= kMaxPaddedDegree ? degree : 0;
    const auto D = static_cast<std::size_t>(ws.slot_degree);
    const auto pad = static_cast<std::int32_t>(m.bonds.size());  // the zero entry
    ws.slot_bond.assign(D * n, pad);
    ws.slot_sign.assign(D * n, 1.0);
    for (std::size_t p = 0; p < n && D > 0; ++p) {
        std::size_t d = 0;
        for (std::int32_t q = m.slot_begin[p]; q < m.slot_begin[p + 1]; ++q, ++d) {
            const BondSlot sl = m.slots[static_cast<std::size_t>(q)];
            ws.slot_bond[d * n + p] = sl.bond;
            ws.slot_sign[d * n + p] = sl.other > static_cast<std::int32_t>(p) ? 1.0 : -1.0;
        }
    }
}

}  // namespace

double deterministic_sum(Workspace& ws, std::int32_t n, const double* values) {
    return deterministic_sum_of(ws, n, [=](std::int32_t p) { return values[p]; });
}

double max_of(std::int32_t n, const double* values) {
    double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    std::int32_t p = 0;
    for (; p + 8 <= n; p += 8)
        for (int l = 0; l < 8; ++l) acc[l] = std::max(acc[l], values[p + l]);
    for (int l = 0; p < n; ++p, ++l) acc[l] = std::max(acc[l], values[p]);
    return std::max(std::max(std::max(acc[0], acc[1]), std::max(acc[2], acc[3])),
                    std::max(std::max(acc[4], acc[5]), std::max(acc[6], acc[7])));
}

void refresh_bond_mask(const Model& m, const State& s, Workspace& ws) {
    const std::size_t nb = m.bonds.size();
    ws.bond_on.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) ws.bond_on[b] = s.bond_broken[b] ? 0.0 : 1.0;
    ws.bond_rbreak.assign(nb, std::numeric_limits<double>::infinity());
    for (std::int32_t b : m.breakable_bonds) {
        const auto q = static_cast<std::size_t>(b);
        if (!s.bond_broken[q]) ws.bond_rbreak[q] = m.r_break_of_class[m.bonds[q].break_class];
    }
    // One entry more than there are bonds: the zero force the padded slots point at.
    for (auto* v : {&ws.bond_fx, &ws.bond_fz}) v->assign(nb + 1, 0.0);
    for (auto* v : {&ws.bond_r, &ws.bond_e}) v->resize(nb);
    if (ws.slot_layout_n != m.n) build_slot_layout(m, ws);
}

double compute_elastic_forces(const Model& m, const State& s, Workspace& ws) {
    const RepulsionLaw repulsion{m.k, m.r0};
    if (ws.bond_on.size() != m.bonds.size() || ws.slot_layout_n != m.n) refresh_bond_mask(m, s, ws);
    // Unbreakable scenes never run the break test: no threshold compare in the pass either.
    ws.bonds_over_rbreak =
        m.breakable_bonds.empty() ? bond_pass<false>(m, s, ws) : bond_pass<true>(m, s, ws);

    const double* bfx = ws.bond_fx.data();
    const double* bfz = ws.bond_fz.data();
    double* fx = ws.fx.data();
    double* fz = ws.fz.data();
    const std::int32_t* sb = ws.slot_bond.data();
    const double* sg = ws.slot_sign.data();
    if (ws.slot_degree >= 1)
        kPaddedGathers[static_cast<std::size_t>(ws.slot_degree - 1)](m.n, sb, sg, bfx, bfz, fx, fz);
    else
        gather_csr(m, bfx, bfz, fx, fz);
    double ep = deterministic_sum(ws, static_cast<std::int32_t>(m.bonds.size()), ws.bond_e.data());

    // Unbonded repulsion: few pairs, applied serially in sorted pair order (deterministic).
    for (const Contact& c : ws.contacts) {
        const double f = repulsion.force_along_er(c.r);
        fx[c.i] += f * c.ex;
        fz[c.i] += f * c.ez;
        fx[c.j] -= f * c.ex;
        fz[c.j] -= f * c.ez;
        ep += repulsion.energy(c.r);
    }
    return ep;
}

}  // namespace lsm
