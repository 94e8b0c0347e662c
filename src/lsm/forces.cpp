#include "lsm/forces.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lsm {

namespace {
constexpr std::int32_t kBlock = 1024;  // reduction block: fixed, independent of threads
}

double deterministic_sum(Workspace& ws, std::int32_t n, const double* values) {
    const std::int32_t nblocks = (n + kBlock - 1) / kBlock;
    ws.partial.resize(static_cast<std::size_t>(nblocks));
#pragma omp parallel for schedule(static)
    for (std::int32_t b = 0; b < nblocks; ++b) {
        // Eight interleaved accumulators: a fixed summation order (same bits for any thread
        // count) without one long dependency chain.
        double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        const std::int32_t begin = b * kBlock, end = std::min(n, (b + 1) * kBlock);
        std::int32_t p = begin;
        for (; p + 8 <= end; p += 8)
            for (int l = 0; l < 8; ++l) acc[l] += values[p + l];
        for (int l = 0; p < end; ++p, ++l) acc[l] += values[p];
        ws.partial[static_cast<std::size_t>(b)] =
            ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    }
    double total = 0.0;
    for (double v : ws.partial) total += v;
    return total;
}

void refresh_bond_mask(const Model& m, const State& s, Workspace& ws) {
    const std::size_t nb = m.bonds.size();
    ws.bond_on.resize(nb);
    for (std::size_t b = 0; b < nb; ++b) ws.bond_on[b] = s.bond_broken[b] ? 0.0 : 1.0;
    for (auto* v : {&ws.bond_fx, &ws.bond_fz, &ws.bond_r, &ws.bond_e}) v->resize(nb);
}

double compute_elastic_forces(const Model& m, const State& s, Workspace& ws) {
    const BondLaw bond{m.k, m.r0};
    const RepulsionLaw repulsion{m.k, m.r0};
    if (ws.bond_on.size() != m.bonds.size()) refresh_bond_mask(m, s, ws);
    const double* x = s.x.data();
    const double* z = s.z.data();
    const std::int32_t* bi = m.bond_i.data();
    const std::int32_t* bj = m.bond_j.data();
    const double* on = ws.bond_on.data();
    double* bfx = ws.bond_fx.data();
    double* bfz = ws.bond_fz.data();
    double* br = ws.bond_r.data();
    double* be = ws.bond_e.data();
    const auto nb = static_cast<std::int32_t>(m.bonds.size());
    const double L = m.periodic_x ? m.length_x : 0.0;
    const double half_L = m.periodic_x ? 0.5 * m.length_x : std::numeric_limits<double>::infinity();

    // Each bond once (Eq. 6), branch-free so the loop vectorises: force on the bond's first
    // particle along e_r = (x_i - x_j)/r, its length, its energy (Eq. 1 without V0).
#pragma omp parallel for simd schedule(static)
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
    }
    // Each particle gathers its bonds in slot order: the sums do not depend on the thread
    // count, and Newton's third law holds bit for bit (the partner gets the exact negation).
    const BondSlot* slots = m.slots.data();
    const std::int32_t* begin = m.slot_begin.data();
    double* fx = ws.fx.data();
    double* fz = ws.fz.data();
#pragma omp parallel for schedule(static)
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
    double ep = deterministic_sum(ws, nb, be);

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
