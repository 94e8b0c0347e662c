#include "lsm/lattice.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace lsm {
namespace {

// Fills the derived topology of a model whose particles and bonds are set: per-particle bond
// slots (CSR, in bond order so force sums have a fixed order), the breakable-bond list and
// the particle-kind lists.
void finish_topology(Model& m) {
    m.slot_begin.assign(static_cast<std::size_t>(m.n) + 1, 0);
    for (const Bond& b : m.bonds) {
        if (b.i >= b.j || b.i < 0 || b.j >= m.n) throw std::invalid_argument("bond with i >= j");
        ++m.slot_begin[static_cast<std::size_t>(b.i) + 1];
        ++m.slot_begin[static_cast<std::size_t>(b.j) + 1];
    }
    for (std::size_t p = 0; p < static_cast<std::size_t>(m.n); ++p)
        m.slot_begin[p + 1] += m.slot_begin[p];
    m.slots.assign(static_cast<std::size_t>(m.slot_begin.back()), BondSlot{});
    std::vector<std::int32_t> fill(m.slot_begin.begin(), m.slot_begin.end() - 1);
    m.breakable_bonds.clear();
    m.bond_i.resize(m.bonds.size());
    m.bond_j.resize(m.bonds.size());
    for (std::size_t bi = 0; bi < m.bonds.size(); ++bi) {
        const Bond& b = m.bonds[bi];
        const auto id = static_cast<std::int32_t>(bi);
        m.bond_i[bi] = b.i;
        m.bond_j[bi] = b.j;
        m.slots[static_cast<std::size_t>(fill[static_cast<std::size_t>(b.i)]++)] = {b.j, id};
        m.slots[static_cast<std::size_t>(fill[static_cast<std::size_t>(b.j)]++)] = {b.i, id};
        // "Unbreakable" is a class of its own: such bonds never enter the break test.
        if (std::isfinite(m.r_break_of_class.at(b.break_class))) m.breakable_bonds.push_back(id);
    }
    m.top_plate.clear();
    m.bottom_plate.clear();
    m.free_particles.clear();
    for (std::int32_t p = 0; p < m.n; ++p) {
        switch (m.kind[static_cast<std::size_t>(p)]) {
            case ParticleKind::top_plate:
                m.top_plate.push_back(p);
                break;
            case ParticleKind::bottom_plate:
                m.bottom_plate.push_back(p);
                break;
            case ParticleKind::free:
                m.free_particles.push_back(p);
                break;
        }
    }
}

void set_material(Model& m, const Params& p) {
    m.params = p;
    m.mu = p.material.mu;
    m.viscosity = p.material.viscosity;
    m.normal_force =
        normal_force_from_mpa(p.loading.sigma_n_mpa, p.loading.rho_kg_m3, p.loading.vp_km_s);
    m.plate_speed = p.loading.plate_speed_vp * model_vp();
    m.r_break_of_class = {p.material.r_break.block};
}

State initial_state(const Model& m, std::vector<double> x, std::vector<double> z) {
    State s;
    s.x = std::move(x);
    s.z = std::move(z);
    s.vx.assign(static_cast<std::size_t>(m.n), 0.0);
    s.vz.assign(static_cast<std::size_t>(m.n), 0.0);
    // Plates move at their prescribed horizontal speed from the start.
    for (std::int32_t p : m.top_plate) s.vx[static_cast<std::size_t>(p)] = m.plate_speed;
    for (std::int32_t p : m.bottom_plate) s.vx[static_cast<std::size_t>(p)] = -m.plate_speed;
    s.bond_broken.assign(m.bonds.size(), 0);
    s.heat.assign(static_cast<std::size_t>(m.n), 0.0);
    s.dt.next = m.params.time.dt;
    return s;
}

}  // namespace

Scene build_two_blocks(const Params& p) {
    LatticeSpec spec;
    spec.nx = p.geometry.nx;
    spec.nrows = 2 * p.geometry.block_rows;
    spec.fault_row = p.geometry.block_rows;
    spec.plates = true;
    spec.periodic_x = true;
    return build_lattice(p, spec);
}

Scene build_lattice(const Params& p, const LatticeSpec& spec) {
    Scene sc;
    Model& m = sc.model;
    set_material(m, p);
    const int nx = spec.nx;
    if (nx < 3 || spec.nrows < 2) throw std::invalid_argument("lattice too small");
    m.nx = nx;
    m.nrows = spec.nrows;
    m.n = nx * m.nrows;
    m.periodic_x = spec.periodic_x;
    m.length_x = spec.periodic_x ? nx * m.r0 : 0.0;
    m.row_spacing = std::sqrt(3.0) / 2.0 * m.r0;

    const auto n = static_cast<std::size_t>(m.n);
    std::vector<double> x(n), z(n);
    m.kind.assign(n, ParticleKind::free);
    m.open_face.assign(n, 0);
    auto id = [nx](int row, int col) { return row * nx + ((col % nx) + nx) % nx; };
    for (int r = 0; r < m.nrows; ++r) {
        for (int c = 0; c < nx; ++c) {
            const auto q = static_cast<std::size_t>(id(r, c));
            x[q] = (c + 0.5 * (r % 2)) * m.r0;
            z[q] = r * m.row_spacing;
            if (spec.plates && r == 0) m.kind[q] = ParticleKind::bottom_plate;
            if (spec.plates && r == m.nrows - 1) m.kind[q] = ParticleKind::top_plate;
        }
    }
    auto add = [&](int a, int b) { m.bonds.push_back({std::min(a, b), std::max(a, b), 0}); };
    for (int r = 0; r < m.nrows; ++r) {
        for (int c = 0; c < nx; ++c) {
            const int a = id(r, c);
            if (spec.periodic_x || c + 1 < nx) add(a, id(r, c + 1));  // along the row
            if (r + 1 == m.nrows) continue;
            // The row above is shifted by +r0/2 when r is even: its neighbours are columns
            // c-1 and c; when r is odd they are c and c+1.
            const int c0 = (r % 2 == 0) ? c - 1 : c;
            for (int cc : {c0, c0 + 1}) {
                if (!spec.periodic_x && (cc < 0 || cc >= nx)) continue;
                const int b = id(r + 1, cc);
                if (r + 1 != spec.fault_row) {
                    add(a, b);
                } else {  // across the fault: lattice neighbours, not bonded
                    m.open_face[static_cast<std::size_t>(a)] = 1;
                    m.open_face[static_cast<std::size_t>(b)] = 1;
                }
            }
        }
    }
    std::sort(m.bonds.begin(), m.bonds.end(),
              [](const Bond& u, const Bond& v) { return u.i != v.i ? u.i < v.i : u.j < v.j; });
    finish_topology(m);
    sc.state = initial_state(m, std::move(x), std::move(z));
    return sc;
}

Scene build_custom(const Params& p, double length_x, std::vector<double> x, std::vector<double> z,
                   std::vector<ParticleKind> kind, std::vector<Bond> bonds,
                   std::vector<std::uint8_t> open_face) {
    Scene sc;
    Model& m = sc.model;
    set_material(m, p);
    m.n = static_cast<int>(x.size());
    if (z.size() != x.size() || kind.size() != x.size() || open_face.size() != x.size())
        throw std::invalid_argument("build_custom: array sizes differ");
    m.periodic_x = length_x > 0.0;
    m.length_x = m.periodic_x ? length_x : 0.0;
    m.row_spacing = std::sqrt(3.0) / 2.0 * m.r0;
    m.kind = std::move(kind);
    m.open_face = std::move(open_face);
    m.bonds = std::move(bonds);
    finish_topology(m);
    sc.state = initial_state(m, std::move(x), std::move(z));
    return sc;
}

}  // namespace lsm
