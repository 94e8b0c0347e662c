#include "lsm/contacts.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "lsm/parallel.hpp"

namespace lsm {
namespace {

void rebuild_surface(const Model& m, const State& s, Workspace& ws) {
    ws.surface.clear();
    for (std::int32_t p = 0; p < m.n; ++p) {
        bool open = m.open_face[static_cast<std::size_t>(p)] != 0;
        for (std::int32_t q = m.slot_begin[static_cast<std::size_t>(p)];
             !open && q < m.slot_begin[static_cast<std::size_t>(p) + 1]; ++q)
            open = s.bond_broken[static_cast<std::size_t>(
                       m.slots[static_cast<std::size_t>(q)].bond)] != 0;
        if (open) ws.surface.push_back(p);
    }
    ws.surface_dirty = false;
    ws.candidates_valid = false;
}

bool intact_bond(const Model& m, const State& s, std::int32_t i, std::int32_t j) {
    for (std::int32_t q = m.slot_begin[static_cast<std::size_t>(i)];
         q < m.slot_begin[static_cast<std::size_t>(i) + 1]; ++q) {
        const BondSlot sl = m.slots[static_cast<std::size_t>(q)];
        if (sl.other == j) return s.bond_broken[static_cast<std::size_t>(sl.bond)] == 0;
    }
    return false;
}

bool moved_beyond_skin(const Model& m, const State& s, const Workspace& ws) {
    const double limit2 = 0.25 * ws.skin * ws.skin;
    for (std::size_t k = 0; k < ws.surface.size(); ++k) {
        const auto p = static_cast<std::size_t>(ws.surface[k]);
        const double dx = min_image(m, s.x[p] - ws.ref_x[k]);
        const double dz = s.z[p] - ws.ref_z[k];
        if (dx * dx + dz * dz > limit2) return true;
    }
    return false;
}

// The cell grid of the candidate search over the reference positions: cells at least
// `cutoff` wide, so that only a cell's 3x3 neighbourhood can hold a partner.
struct CellGrid {
    double xmin = 0.0, zmin = 0.0;
    double cell = 0.0;  // cell height (and width, unless the grid wraps)
    double wx = 0.0;    // cell width
    bool wrap = false;  // periodic along x with at least 3 columns
    std::int64_t ncx = 1, ncz = 1;

    std::int64_t cx_of(double xv) const {
        const double u = wrap ? xv / wx : (xv - xmin) / wx;
        return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(u)), 0, ncx - 1);
    }
    std::int64_t cz_of(double zv) const {
        return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((zv - zmin) / cell)),
                                        0, ncz - 1);
    }
};

// Copies the surface particles' positions into ws.ref_x/ref_z (where the skin is measured
// from); false if one is not finite.
bool take_reference_positions(const State& s, Workspace& ws) {
    const std::size_t ns = ws.surface.size();
    ws.ref_x.resize(ns);
    ws.ref_z.resize(ns);
    bool finite = true;
    for (std::size_t k = 0; k < ns; ++k) {
        ws.ref_x[k] = s.x[static_cast<std::size_t>(ws.surface[k])];
        ws.ref_z[k] = s.z[static_cast<std::size_t>(ws.surface[k])];
        finite = finite && std::isfinite(ws.ref_x[k]) && std::isfinite(ws.ref_z[k]);
    }
    return finite;
}

// The grid over the reference positions' bounding box. Scattered particles could ask for a
// huge grid: it is coarsened until it has O(ns) cells.
CellGrid make_grid(const Model& m, const Workspace& ws, double cutoff) {
    const std::size_t ns = ws.surface.size();
    CellGrid g;
    double xmax = ws.ref_x[0], zmax = ws.ref_z[0];
    g.xmin = xmax;
    g.zmin = zmax;
    for (std::size_t k = 1; k < ns; ++k) {
        g.xmin = std::min(g.xmin, ws.ref_x[k]);
        xmax = std::max(xmax, ws.ref_x[k]);
        g.zmin = std::min(g.zmin, ws.ref_z[k]);
        zmax = std::max(zmax, ws.ref_z[k]);
    }
    g.cell = cutoff;
    for (;;) {
        g.wrap = m.periodic_x && std::floor(m.length_x / g.cell) >= 3.0;
        g.ncx = g.wrap ? static_cast<std::int64_t>(std::floor(m.length_x / g.cell))
                       : static_cast<std::int64_t>(std::floor((xmax - g.xmin) / g.cell)) + 1;
        if (m.periodic_x && !g.wrap) g.ncx = 1;  // short periodic box: one column, min image
        g.ncz = static_cast<std::int64_t>(std::floor((zmax - g.zmin) / g.cell)) + 1;
        if (g.ncx * g.ncz <= 4 * static_cast<std::int64_t>(ns) + 64) break;
        g.cell *= 2.0;
    }
    g.wx = g.wrap ? m.length_x / static_cast<double>(g.ncx) : g.cell;
    return g;
}

// Sorts the surface particles into the grid's cells (ws.cell_of, cell_start, cell_items: a
// counting sort, stable in the surface order).
void bin_into_cells(const CellGrid& g, Workspace& ws) {
    const std::size_t ns = ws.surface.size();
    const auto ncell = static_cast<std::size_t>(g.ncx * g.ncz);
    ws.cell_of.resize(ns);
    ws.cell_start.assign(ncell + 1, 0);
    ws.cell_items.resize(ns);
    for (std::size_t k = 0; k < ns; ++k) {
        const auto c =
            static_cast<std::int32_t>(g.cz_of(ws.ref_z[k]) * g.ncx + g.cx_of(ws.ref_x[k]));
        ws.cell_of[k] = c;
        ++ws.cell_start[static_cast<std::size_t>(c) + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) ws.cell_start[c + 1] += ws.cell_start[c];
    std::vector<std::int32_t> pos(ws.cell_start.begin(), ws.cell_start.end() - 1);
    for (std::size_t k = 0; k < ns; ++k)
        ws.cell_items[static_cast<std::size_t>(pos[static_cast<std::size_t>(ws.cell_of[k])]++)] =
            static_cast<std::int32_t>(k);
}

// Appends to ws.candidates every unbonded pair (pi < pj) of surface particle k with a particle
// of its 3x3 cell neighbourhood closer than `cutoff` at the reference positions.
void add_candidates_of(const Model& m, const State& s, const CellGrid& g, double cutoff,
                       std::size_t k, Workspace& ws) {
    const double cut2 = cutoff * cutoff;
    const std::int64_t cx = ws.cell_of[k] % g.ncx;
    const std::int64_t cz = ws.cell_of[k] / g.ncx;
    const std::int32_t pi = ws.surface[k];
    for (std::int64_t dzc = -1; dzc <= 1; ++dzc) {
        const std::int64_t zc = cz + dzc;
        if (zc < 0 || zc >= g.ncz) continue;
        const std::int64_t xspan = (g.ncx >= 3 || !g.wrap) ? 1 : 0;
        for (std::int64_t dxc = -xspan; dxc <= xspan; ++dxc) {
            std::int64_t xc = cx + dxc;
            if (g.wrap)
                xc = (xc + g.ncx) % g.ncx;
            else if (xc < 0 || xc >= g.ncx)
                continue;
            const auto c = static_cast<std::size_t>(zc * g.ncx + xc);
            for (std::int32_t it = ws.cell_start[c]; it < ws.cell_start[c + 1]; ++it) {
                const auto l =
                    static_cast<std::size_t>(ws.cell_items[static_cast<std::size_t>(it)]);
                const std::int32_t pj = ws.surface[l];
                if (pj <= pi) continue;
                const double dx = min_image(m, ws.ref_x[k] - ws.ref_x[l]);
                const double dz = ws.ref_z[k] - ws.ref_z[l];
                if (dx * dx + dz * dz >= cut2) continue;
                if (intact_bond(m, s, pi, pj)) continue;
                ws.candidates.push_back(pair_key(pi, pj));
            }
        }
    }
}

// The candidate pairs: surface particles closer than r0 + skin at the reference positions,
// sorted by pair key.
void build_candidates(const Model& m, const State& s, Workspace& ws) {
    ws.candidates.clear();
    const bool finite = take_reference_positions(s, ws);
    ws.candidates_valid = true;
    ++ws.candidate_builds;
    // Non-finite positions (a step about to fail its finiteness check) have no contacts, and
    // must not reach the cell grid (a NaN cell index is undefined behaviour).
    if (ws.surface.size() < 2 || !finite) return;
    const double cutoff = m.r0 + ws.skin;
    const CellGrid grid = make_grid(m, ws, cutoff);
    bin_into_cells(grid, ws);
    for (std::size_t k = 0; k < ws.surface.size(); ++k)
        add_candidates_of(m, s, grid, cutoff, k, ws);
    std::sort(ws.candidates.begin(), ws.candidates.end());
}

}  // namespace

void update_contacts(const Model& m, const State& s, Workspace& ws) {
    if (ws.surface_dirty) rebuild_surface(m, s, ws);
    if (!ws.candidates_valid || moved_beyond_skin(m, s, ws)) build_candidates(m, s, ws);
    // A candidate touches while r < r0; its contact frame as Contact describes it.
    const auto touching = [&](std::uint64_t key, Contact* out) {
        const auto i = static_cast<std::int32_t>(key >> 32);
        const auto j = static_cast<std::int32_t>(key & 0xffffffffu);
        const double dx =
            min_image(m, s.x[static_cast<std::size_t>(i)] - s.x[static_cast<std::size_t>(j)]);
        const double dz = s.z[static_cast<std::size_t>(i)] - s.z[static_cast<std::size_t>(j)];
        const double r2 = dx * dx + dz * dz;
        if (r2 >= m.r0 * m.r0) return false;
        if (!out) return true;
        Contact& c = *out;
        c.i = i;
        c.j = j;
        c.r = std::sqrt(r2);
        c.ex = dx / c.r;
        c.ez = dz / c.r;
        c.tx = -c.ez;
        c.tz = c.ex;
        c.a_dyn = m.mu() * (m.k / m.mass) * (m.r0 - c.r) / m.r0;  // Eq. 10
        return true;
    };
    const auto nc = static_cast<std::int64_t>(ws.candidates.size());
    if (nc < parallel_min_pairs()) {
        ws.contacts.clear();
        Contact c;
        for (std::uint64_t key : ws.candidates)
            if (touching(key, &c)) ws.contacts.push_back(c);
        return;
    }
    // On the threads: each takes one stretch of the candidates, counts its contacts, and then
    // writes them at its stretch's offset: the list in candidate order, as on one thread.
    std::vector<std::int64_t>& offset = ws.contact_offsets;
#pragma omp parallel
    {
        const auto nt = static_cast<std::int64_t>(omp_get_num_threads());
        const auto t = static_cast<std::int64_t>(omp_get_thread_num());
#pragma omp single
        offset.assign(static_cast<std::size_t>(nt) + 1, 0);
        const std::int64_t lo = nc * t / nt, hi = nc * (t + 1) / nt;
        std::int64_t count = 0;
        for (std::int64_t k = lo; k < hi; ++k)
            count += touching(ws.candidates[static_cast<std::size_t>(k)], nullptr) ? 1 : 0;
        offset[static_cast<std::size_t>(t) + 1] = count;
#pragma omp barrier
#pragma omp single
        {
            for (std::size_t q = 1; q < offset.size(); ++q) offset[q] += offset[q - 1];
            ws.contacts.resize(static_cast<std::size_t>(offset.back()));
        }
        auto at = static_cast<std::size_t>(offset[static_cast<std::size_t>(t)]);
        for (std::int64_t k = lo; k < hi; ++k)
            if (touching(ws.candidates[static_cast<std::size_t>(k)], ws.contacts.data() + at)) ++at;
    }
}

}  // namespace lsm
