#include "lsm/forces.hpp"

#include <algorithm>
#include <cmath>

namespace lsm {

namespace {
constexpr std::int32_t kBlock = 1024;  // reduction block: fixed, independent of threads
}

double deterministic_sum(Workspace& ws, std::int32_t n, const double* values) {
    const std::int32_t nblocks = (n + kBlock - 1) / kBlock;
    ws.partial.resize(static_cast<std::size_t>(nblocks));
#pragma omp parallel for schedule(static)
    for (std::int32_t b = 0; b < nblocks; ++b) {
        double acc = 0.0;
        const std::int32_t end = std::min(n, (b + 1) * kBlock);
        for (std::int32_t p = b * kBlock; p < end; ++p) acc += values[p];
        ws.partial[static_cast<std::size_t>(b)] = acc;
    }
    double total = 0.0;
    for (double v : ws.partial) total += v;
    return total;
}

double compute_elastic_forces(const Model& m, const State& s, Workspace& ws) {
    const BondLaw bond{m.k, m.r0};
    const RepulsionLaw repulsion{m.k, m.r0};
    const double* x = s.x.data();
    const double* z = s.z.data();
    const std::uint8_t* broken = s.bond_broken.data();
    const BondSlot* slots = m.slots.data();
    const std::int32_t* begin = m.slot_begin.data();
    double* fx = ws.fx.data();
    double* fz = ws.fz.data();
    double* pe = ws.pe_bond.data();

#pragma omp parallel for schedule(static)
    for (std::int32_t p = 0; p < m.n; ++p) {
        double sx = 0.0, sz = 0.0, e = 0.0;
        for (std::int32_t q = begin[p]; q < begin[p + 1]; ++q) {
            const BondSlot sl = slots[q];
            if (broken[sl.bond]) continue;
            const double dx = min_image(m, x[p] - x[sl.other]);
            const double dz = z[p] - z[sl.other];
            const double r = std::sqrt(dx * dx + dz * dz);
            const double f = bond.force_along_er(r) / r;  // e_r = (dx, dz) / r
            sx += f * dx;
            sz += f * dz;
            if (p < sl.other) e += bond.energy(r);
        }
        fx[p] = sx;
        fz[p] = sz;
        pe[p] = e;
    }
    double ep = deterministic_sum(ws, m.n, pe);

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
