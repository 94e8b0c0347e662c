#include "lsm/forces.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

namespace lsm {

namespace {

// One bond of a run (bond_run below): its force on the first particle stored at position q,
// its energy and whether the break test must look at it returned.
struct BondOut {
    double energy;
    int over;  // intact and past its r_break (+inf if unbreakable); a NaN length counts
};
template <bool kBreakTest>
inline BondOut bond_one(const BondLaw bond, double xi, double zi, double xj, double zj, double lim,
                        double L, double half_L, double& fx, double& fz) {
    const Separation d = separation(xi, zi, xj, zj, L, half_L);
    const double on = lim > 0.0 ? 1.0 : 0.0;  // 0 for a broken bond (limit -inf)
    const double f = on * bond.force_along_er(d.r) / d.r;
    fx = f * d.dx;
    fz = f * d.dz;
    return {on * bond.energy(d.r), kBreakTest ? (lim > 0.0) & !(d.r <= lim) : 0};
}

// One run of bond_pass (below): its bonds' particles are consecutive. Its energy is summed
// in eight lanes, bond t in lane t mod 8 in ascending t, the lanes then added pairwise: a
// fixed order whatever the thread or the vector width (explicit lanes, not a SIMD reduction,
// whose order is the compiler's), so that E_p needs no per-bond array stored and read back.
template <bool kBreakTest>
std::int64_t bond_run(const Workspace::BondRun run, const BondLaw bond, const double* x,
                      const double* z, const double* __restrict limit, double* __restrict bfx,
                      double* __restrict bfz, double& energy, double L, double half_L) {
    const double* xi = x + run.i;
    const double* xj = x + run.j;
    const double* zi = z + run.i;
    const double* zj = z + run.j;
    const double* lim = limit + run.pos;
    double* fx = bfx + run.pos;
    double* fz = bfz + run.pos;
    double acc[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    std::int64_t run_over = 0;
    std::int32_t t = 0;
    for (; t + 8 <= run.len; t += 8) {
#pragma omp simd reduction(+ : run_over)
        for (std::int32_t l = 0; l < 8; ++l) {
            const std::int32_t u = t + l;
            const BondOut o = bond_one<kBreakTest>(bond, xi[u], zi[u], xj[u], zj[u], lim[u], L,
                                                   half_L, fx[u], fz[u]);
            acc[l] += o.energy;
            run_over += o.over;
        }
    }
    for (std::int32_t l = 0; t < run.len; ++t, ++l) {
        const BondOut o =
            bond_one<kBreakTest>(bond, xi[t], zi[t], xj[t], zj[t], lim[t], L, half_L, fx[t], fz[t]);
        acc[l] += o.energy;
        run_over += o.over;
    }
    energy = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    return run_over;
}

// fn(k) for every run k of `runs`, whose starts (run.*start, ascending) cover [0, n) in order,
// on the threads: each takes the runs that start in its share of [0, n), the shares following
// each thread's measured speed (balanced_split.hpp). Returns the sum of what fn returns.
template <class Run, class Fn>
std::int64_t runs_on_threads(BalancedSplit& split, const Run* runs, std::int32_t nruns,
                             std::int32_t Run::*start, std::int64_t n, Fn&& fn) {
    const auto first_at = [=](std::int64_t at) {
        const Run* it = std::partition_point(runs, runs + nruns, [&](const Run& r) {
            return static_cast<std::int64_t>(r.*start) < at;
        });
        return static_cast<std::int32_t>(it - runs);
    };
    const auto run_start = [=](std::int64_t at) -> std::int64_t {
        const std::int32_t k = first_at(at);
        return k < nruns ? runs[k].*start : n;
    };
    return balanced_parallel(split, n, run_start, [&](std::int64_t lo, std::int64_t hi) {
        std::int64_t own = 0;
        for (std::int32_t k = first_at(lo), end = first_at(hi); k < end; ++k) own += fn(k);
        return own;
    });
}

// Eq. 6 for every bond once, branch-free so the loop vectorises, run by run of the lattice
// order (workspace.hpp): the particles of a run's bonds are consecutive, so x[i], x[j] are
// contiguous loads. The force on the bond's first particle along e_r = (x_i - x_j)/r at the
// bond's position; the energies (Eq. 1 without V0) summed per run into bond_run_energy; no
// length stored (the break test computes it again). With kBreakTest it also counts
// bonds past their break threshold, so that the break test (Eq. 2) is skipped in the steps
// where none is.
template <bool kBreakTest>
std::int64_t bond_pass(const Model& m, const State& s, Workspace& ws) {
    const BondLaw bond{m.k, m.r0};
    const double* x = s.x.data();
    const double* z = s.z.data();
    const double* limit = ws.bond_limit.data();
    double* bfx = ws.bond_fx.data();
    double* bfz = ws.bond_fz.data();
    double* run_energy = ws.bond_run_energy.data();
    const Workspace::BondRun* runs = ws.bond_runs.data();
    const auto nruns = static_cast<std::int32_t>(ws.bond_runs.size());
    const auto nb = static_cast<std::int32_t>(m.bonds.size());
    const double L = m.periodic_x ? m.length_x : 0.0;
    const double half_L = m.periodic_x ? 0.5 * m.length_x : std::numeric_limits<double>::infinity();
    // (a lambda's loop stayed scalar: it reloaded the captures through the closure)
    const auto run_pass = [=](std::int32_t k) {
        return bond_run<kBreakTest>(runs[k], bond, x, z, limit, bfx, bfz, run_energy[k], L, half_L);
    };
    std::int64_t over = 0;
    if (nb < parallel_min_items()) {
        for (std::int32_t k = 0; k < nruns; ++k) over += run_pass(k);
        return over;
    }
    // On the threads by measured speed: within a stripe the rows' bonds (both particles in one
    // stream) cost less than the diagonal ones, and the vCPUs may differ. Each bond's values are
    // its own, so any split gives the same bits; the count is an integer sum.
    return runs_on_threads(ws.bond_split, runs, nruns, &Workspace::BondRun::pos, nb, run_pass);
}

// The per-particle sums of one slot run (workspace.hpp), D slots known at compile time so the
// slot loop unrolls and the particles run in SIMD lanes. Each particle adds its bonds in slot
// order, +f for its first-particle bonds, -f (an exact negation) for the others: the sums do
// not depend on the thread count, and Newton's third law holds bit for bit.
template <std::size_t D>
void gather_run(std::int32_t len, const std::int32_t* pos, const double* sign,
                const double* __restrict bfx, const double* __restrict bfz, double* __restrict fx,
                double* __restrict fz) {
    std::array<const double*, D> px{}, pz{};
    std::array<double, D> sg{};
    for (std::size_t d = 0; d < D; ++d) {
        px[d] = bfx + pos[d];
        pz[d] = bfz + pos[d];
        sg[d] = sign[d];
    }
#pragma omp simd
    for (std::int32_t t = 0; t < len; ++t) {
        double sx = 0.0, sz = 0.0;
        for (std::size_t d = 0; d < D; ++d) {
            sx += sg[d] * px[d][t];
            sz += sg[d] * pz[d][t];
        }
        fx[t] = sx;
        fz[t] = sz;
    }
}

// The same for any degree (rare: more slots than kMaxUnrolledDegree).
void gather_run_any(std::int32_t len, std::int32_t degree, const std::int32_t* pos,
                    const double* sign, const double* bfx, const double* bfz, double* fx,
                    double* fz) {
    for (std::int32_t t = 0; t < len; ++t) {
        double sx = 0.0, sz = 0.0;
        for (std::int32_t d = 0; d < degree; ++d) {
            sx += sign[d] * bfx[pos[d] + t];
            sz += sign[d] * bfz[pos[d] + t];
        }
        fx[t] = sx;
        fz[t] = sz;
    }
}

constexpr int kMaxUnrolledDegree = 8;
using GatherRun = void (*)(std::int32_t, const std::int32_t*, const double*, const double*,
                           const double*, double*, double*);
// gather_run<0> ... gather_run<kMaxUnrolledDegree>, indexed by degree.
template <std::size_t... I>
constexpr auto unrolled_gathers(std::index_sequence<I...>) {
    return std::array<GatherRun, sizeof...(I)>{&gather_run<I>...};
}
constexpr auto kGatherRuns =
    unrolled_gathers(std::make_index_sequence<static_cast<std::size_t>(kMaxUnrolledDegree) + 1>{});

void gather_forces(const Model& m, Workspace& ws, double* fx, double* fz) {
    const Workspace::SlotRun* runs = ws.slot_runs.data();
    const auto nruns = static_cast<std::int32_t>(ws.slot_runs.size());
    const std::int32_t* pos = ws.slot_run_pos.data();
    const double* sign = ws.slot_run_sign.data();
    const double* bfx = ws.bond_fx.data();
    const double* bfz = ws.bond_fz.data();
    const auto gather = [=](std::int32_t k) {
        const Workspace::SlotRun run = runs[k];
        const std::int32_t* rp = pos + run.first;
        const double* rs = sign + run.first;
        if (run.degree <= kMaxUnrolledDegree)
            kGatherRuns[static_cast<std::size_t>(run.degree)](run.len, rp, rs, bfx, bfz, fx + run.p,
                                                              fz + run.p);
        else
            gather_run_any(run.len, run.degree, rp, rs, bfx, bfz, fx + run.p, fz + run.p);
    };
    if (m.n < parallel_min_items()) {
        for (std::int32_t k = 0; k < nruns; ++k) gather(k);
        return;
    }
    // On the threads by measured speed (runs differ in degree and length). Each particle's
    // sums are its own, so any split gives the same bits.
    runs_on_threads(ws.gather_split, runs, nruns, &Workspace::SlotRun::p, m.n, [&](std::int32_t k) {
        gather(k);
        return std::int64_t{0};
    });
}

// The lattice order (workspace.hpp) and its runs, from the Model's bonds and slots.
void build_bond_layout(const Model& m, Workspace& ws) {
    const std::size_t nb = m.bonds.size();
    const auto n = static_cast<std::size_t>(m.n);
    // Rank of each bond among its first particle's bonds (in bond order).
    std::vector<std::int32_t> rank(nb), seen(n, 0);
    for (std::size_t b = 0; b < nb; ++b) rank[b] = seen[static_cast<std::size_t>(m.bond_i[b])]++;
    std::vector<std::int32_t> order(nb);
    for (std::size_t b = 0; b < nb; ++b) order[b] = static_cast<std::int32_t>(b);
    const auto stripe = [&](std::size_t b) {  // of the bond's first particle
        return static_cast<std::int64_t>(m.bond_i[b]) * Workspace::kBondStripes / m.n;
    };
    std::sort(order.begin(), order.end(), [&](std::int32_t a, std::int32_t b) {
        const auto ua = static_cast<std::size_t>(a), ub = static_cast<std::size_t>(b);
        if (stripe(ua) != stripe(ub)) return stripe(ua) < stripe(ub);
        if (rank[ua] != rank[ub]) return rank[ua] < rank[ub];
        return m.bond_i[ua] < m.bond_i[ub];  // (rank, first particle) is unique
    });
    ws.bond_pos.assign(nb, 0);
    ws.bond_runs.clear();
    for (std::size_t q = 0; q < nb; ++q) {
        const auto b = static_cast<std::size_t>(order[q]);
        ws.bond_pos[b] = static_cast<std::int32_t>(q);
        const std::int32_t i = m.bond_i[b], j = m.bond_j[b];
        if (!ws.bond_runs.empty()) {
            Workspace::BondRun& run = ws.bond_runs.back();
            if (i == run.i + run.len && j == run.j + run.len) {
                ++run.len;
                continue;
            }
        }
        ws.bond_runs.push_back({static_cast<std::int32_t>(q), i, j, 1});
    }
    ws.slot_runs.clear();
    ws.slot_run_pos.clear();
    ws.slot_run_sign.clear();
    for (std::int32_t p = 0; p < m.n; ++p) {
        const std::int32_t begin = m.slot_begin[static_cast<std::size_t>(p)];
        const std::int32_t degree = m.slot_begin[static_cast<std::size_t>(p) + 1] - begin;
        auto slot_pos = [&](std::int32_t d) {
            return ws.bond_pos[static_cast<std::size_t>(
                m.slots[static_cast<std::size_t>(begin + d)].bond)];
        };
        auto slot_sign = [&](std::int32_t d) {
            return m.slots[static_cast<std::size_t>(begin + d)].other > p ? 1.0 : -1.0;
        };
        bool extends = false;
        if (!ws.slot_runs.empty()) {
            const Workspace::SlotRun& run = ws.slot_runs.back();
            extends = run.degree == degree;
            for (std::int32_t d = 0; extends && d < degree; ++d) {
                const auto r = static_cast<std::size_t>(run.first + d);
                extends = slot_pos(d) == ws.slot_run_pos[r] + run.len &&
                          slot_sign(d) == ws.slot_run_sign[r];
            }
        }
        if (extends) {
            ++ws.slot_runs.back().len;
            continue;
        }
        ws.slot_runs.push_back({p, 1, degree, static_cast<std::int32_t>(ws.slot_run_pos.size())});
        for (std::int32_t d = 0; d < degree; ++d) {
            ws.slot_run_pos.push_back(slot_pos(d));
            ws.slot_run_sign.push_back(slot_sign(d));
        }
    }
    ws.bond_layout_n = m.n;
}

bool bond_layout_current(const Model& m, const Workspace& ws) {
    return ws.bond_layout_n == m.n && ws.bond_pos.size() == m.bonds.size();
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
    if (!bond_layout_current(m, ws)) build_bond_layout(m, ws);
    const std::size_t nb = m.bonds.size();
    const std::int32_t* pos = ws.bond_pos.data();
    ws.bond_limit.assign(nb, std::numeric_limits<double>::infinity());
    for (std::int32_t b : m.breakable_bonds) {
        const auto q = static_cast<std::size_t>(b);
        ws.bond_limit[static_cast<std::size_t>(pos[q])] =
            m.r_break_of_class[m.bonds[q].break_class];
    }
    for (std::size_t b = 0; b < nb; ++b)
        if (s.bond_broken[b]) ws.bond_limit[static_cast<std::size_t>(pos[b])] = kBrokenBondLimit;
    ws.bond_fx.resize(nb);
    ws.bond_fz.resize(nb);
    ws.bond_run_energy.resize(ws.bond_runs.size());
}

double compute_elastic_forces(const Model& m, const State& s, Workspace& ws) {
    const RepulsionLaw repulsion{m.k, m.r0};
    if (ws.bond_limit.size() != m.bonds.size() || !bond_layout_current(m, ws))
        refresh_bond_mask(m, s, ws);
    // Unbreakable scenes never run the break test: no threshold compare in the pass either.
    ws.bonds_over_rbreak =
        m.breakable_bonds.empty() ? bond_pass<false>(m, s, ws) : bond_pass<true>(m, s, ws);

    double* fx = ws.fx.data();
    double* fz = ws.fz.data();
    gather_forces(m, ws, fx, fz);
    // E_p: the runs' energies (each summed in its fixed lanes by the pass) summed in run order.
    // The runs are a function of the model alone, so the sum is deterministic; E_p moves
    // nothing, only the ledger's last bits depend on this order.
    double ep = deterministic_sum(ws, static_cast<std::int32_t>(ws.bond_runs.size()),
                                  ws.bond_run_energy.data());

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
