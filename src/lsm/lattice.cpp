#include "lsm/lattice.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string_view>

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
    // The loading at t = 0 (the schedule's first segment, if any: load_at).
    const LoadAt start = load_at(p.loading, 0.0);
    m.normal_force =
        normal_force_from_mpa(start.sigma_n_mpa, p.loading.rho_kg_m3, p.loading.vp_km_s);
    m.plate_speed = start.plate_speed_vp * model_vp();
    m.smallest_load_ratio =
        p.loading.schedule.empty() ? 1.0 : smallest_sigma_n_mpa(p.loading) / start.sigma_n_mpa;
    m.machine_stiffness = p.loading.machine_stiffness_mpa_per_r0 < kRigidMachine
                              ? normal_force_from_mpa(p.loading.machine_stiffness_mpa_per_r0,
                                                      p.loading.rho_kg_m3, p.loading.vp_km_s)
                              : kRigidMachine;
    const BreakClasses& rb = p.material.r_break;
    m.r_break_of_class = {rb.block, rb.grain, rb.between_grains, rb.gouge_block};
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

// ---------------------------------------------------------------------------------------------
// Random streams. Each purpose ("fault.lower", "gouge.tiling", ...) has its own stream derived
// from the geometry seed and the purpose's name, so adding a purpose never shifts another's
// numbers. SplitMix64 and our own uniform/normal transforms are fully specified (unlike the
// standard library's distributions), so a seed builds the same lattice everywhere. Nothing
// random is drawn after building: no generator state enters the State or a checkpoint.
// ---------------------------------------------------------------------------------------------

std::uint64_t fnv1a(std::string_view text) {
    std::uint64_t h = 1469598103934665603ULL;
    for (char ch : text) h = (h ^ static_cast<unsigned char>(ch)) * 1099511628211ULL;
    return h;
}

class Stream {
  public:
    Stream(std::int64_t seed, std::string_view purpose)
        : state_(static_cast<std::uint64_t>(seed) * 0x9E3779B97F4A7C15ULL ^ fnv1a(purpose)) {}
    std::uint64_t next() {
        std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
        return z ^ (z >> 31);
    }
    double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
    double normal() {  // Box-Muller, one value per call
        const double u1 = 1.0 - uniform(), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.141592653589793 * u2);
    }
    int below(int n) { return static_cast<int>(uniform() * n); }

  private:
    std::uint64_t state_;
};

// A periodic random profile on nx columns (Fig. 1 roughness): white noise convolved with a
// Gaussian of width `correlation` (r0), mean removed, scaled to peak |h| = amplitude.
std::vector<double> rough_profile(int nx, double amplitude, double correlation, std::int64_t seed,
                                  std::string_view purpose) {
    std::vector<double> h(static_cast<std::size_t>(nx), 0.0);
    if (amplitude <= 0.0) return h;
    Stream rng(seed, purpose);
    std::vector<double> noise(static_cast<std::size_t>(nx));
    for (double& v : noise) v = rng.normal();
    for (int c = 0; c < nx; ++c) {
        double acc = 0.0;
        for (int k = 0; k < nx; ++k) {
            int d = std::abs(c - k);
            d = std::min(d, nx - d);  // periodic distance
            const double u = d / correlation;
            acc += noise[static_cast<std::size_t>(k)] * std::exp(-0.5 * u * u);
        }
        h[static_cast<std::size_t>(c)] = acc;
    }
    double mean = 0.0;
    for (double v : h) mean += v;
    mean /= nx;
    double peak = 0.0;
    for (double& v : h) {
        v -= mean;
        peak = std::max(peak, std::abs(v));
    }
    if (peak > 0.0)
        for (double& v : h) v *= amplitude / peak;
    return h;
}

// Height of a periodic column profile at x (linear between columns at x = c r0).
double profile_at(const std::vector<double>& h, double x) {
    const int nx = static_cast<int>(h.size());
    const double f = std::floor(x);
    const int c = ((static_cast<int>(f) % nx) + nx) % nx;
    const double w = x - f;
    return (1.0 - w) * h[static_cast<std::size_t>(c)] +
           w * h[static_cast<std::size_t>((c + 1) % nx)];
}

// ---------------------------------------------------------------------------------------------
// Grain shapes in axial lattice coordinates (q, r): site (q, r) sits at x = q + r/2,
// z = r sqrt(3)/2, so the six neighbours are (+-1, 0), (0, +-1), (1, -1), (-1, 1).
// ---------------------------------------------------------------------------------------------

struct Axial {
    int q, r;
};

const std::vector<Axial>& shape_sites(GrainShape s) {
    static const std::vector<Axial> shapes[4] = {
        {{0, 0}, {1, 0}, {0, 1}},                                      // triangle
        {{0, 0}, {1, 0}, {0, 1}, {1, 1}},                              // diamond: two triangles
        {{0, 0}, {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, -1}, {-1, 1}},  // hexagon
        // elongated hexagon: two neighbouring centres and their 8 other neighbours
        {{0, 0}, {1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, -1}, {-1, 1}, {2, 0}, {1, 1}, {2, -1}},
    };
    return shapes[static_cast<int>(s)];
}

// The shape turned by `turns` x 60 degrees ((q, r) -> (-r, q + r) per turn) and shifted so
// that its site number `anchor` is the origin.
std::vector<Axial> oriented(GrainShape s, int turns, std::size_t anchor) {
    std::vector<Axial> out = shape_sites(s);
    for (int t = 0; t < turns; ++t)
        for (Axial& a : out) a = {-a.r, a.q + a.r};
    const Axial o = out[anchor];
    for (Axial& a : out) a = {a.q - o.q, a.r - o.r};
    return out;
}

// Tiles the gouge sites of the lattice with grains (docs/MODEL.md, "Grains, gouge and rough
// faults"), so that the numbers of grains of each shape follow the weights. The free gouge sites
// are visited in row-major order; each is covered by the shape furthest behind its quota (its
// weight's fraction of the grains placed so far, plus one) among those that can cover it, placed in
// the snuggest of its placements (6 orientations x each of its sites on this one; see `snugness`),
// ties broken by the seeded stream. A site that no shape can cover becomes a single-site grain.
// Every gouge site ends in exactly one grain; the counts stay within a few grains of their quotas,
// closer than a random sample would, and the seed decides orientations, positions and ties.
class GougeTiler {
  public:
    GougeTiler(Model& m, const Params& p);
    void tile();

  private:
    void cover(int row, int col, int pass);
    bool place_best(int row, int col, int shape);
    bool fits(int row, int col, const std::vector<Axial>& shape);
    int snugness() const;
    void place(GrainShape shape);

    std::int32_t site_of(int row, int q) const;  // -1 if outside the lattice rows
    std::int32_t neighbour(std::int32_t site, const Axial& d) const;
    bool open_site(std::int32_t s) const;   // a gouge site no grain has taken yet
    bool is_free(std::int32_t site) const;  // open, and not in the placement being scored

    Model& m_;
    const int nx_;
    Stream rng_;
    std::vector<std::vector<Axial>> placements_[4];  // of each shape: 6 turns x each site
    double fraction_[4];                             // each shape's share of the grains
    double placed_count_[4] = {0, 0, 0, 0};
    double placed_total_ = 0.0;
    std::vector<std::int32_t> cells_;  // the sites of the placement being tried
    std::vector<std::size_t> order_;   // the order placements are tried in
};

GougeTiler::GougeTiler(Model& m, const Params& p)
    : m_(m), nx_(m.nx), rng_(p.geometry.seed, "gouge.tiling") {
    m.grain.assign(static_cast<std::size_t>(m.n), -1);
    m.grains.clear();
    const GougeParams& g = p.geometry.gouge;
    const double weights[4] = {g.weight_triangle, g.weight_diamond, g.weight_hexagon,
                               g.weight_elongated_hexagon};
    const double total = weights[0] + weights[1] + weights[2] + weights[3];
    for (int k = 0; k < 4; ++k) fraction_[k] = total > 0.0 ? weights[k] / total : 0.0;
    for (int s = 0; s < 4; ++s) {
        const auto shape = static_cast<GrainShape>(s);
        for (int t = 0; t < 6; ++t)
            for (std::size_t a = 0; a < shape_sites(shape).size(); ++a)
                placements_[s].push_back(oriented(shape, t, a));
    }
}

// Two passes over the free gouge sites in row-major order (see `cover`).
void GougeTiler::tile() {
    for (int pass = 0; pass < 2; ++pass)
        for (int row = 0; row < m_.nrows; ++row)
            for (int col = 0; col < nx_; ++col) {
                const auto site = static_cast<std::size_t>(row * nx_ + col);
                if (m_.region[site] == Region::gouge && m_.grain[site] < 0) cover(row, col, pass);
            }
}

// Each site gets the shape furthest behind its quota (target fraction x (grains so far + 1) -
// its count; ties broken at random) that can cover it, else the next such shape. In the first
// pass a site that the shape furthest behind cannot cover, while at least a whole grain behind,
// is skipped: a later grain, placed snugly, may take it, instead of a small shape filling every
// awkward site and drifting the counts away from the quotas. The second pass covers what is
// left with any shape that fits, and a site that no shape can cover becomes a single.
void GougeTiler::cover(int row, int col, int pass) {
    int shapes[4] = {0, 1, 2, 3};
    double deficit[4], tie[4];
    for (int k = 0; k < 4; ++k) {
        deficit[k] = fraction_[k] * (placed_total_ + 1.0) - placed_count_[k];
        tie[k] = rng_.uniform();
    }
    std::sort(shapes, shapes + 4, [&](int u, int v) {
        return deficit[u] != deficit[v] ? deficit[u] > deficit[v] : tie[u] < tie[v];
    });
    for (int k = 0; k < 4; ++k) {
        const int sh = shapes[k];
        if (fraction_[sh] > 0.0 && place_best(row, col, sh)) {
            placed_count_[sh] += 1.0;
            placed_total_ += 1.0;
            return;
        }
        if (pass == 0 && k == 0 && deficit[sh] >= 1.0) return;  // skip the site for now
    }
    if (pass == 1) {
        cells_.assign(1, static_cast<std::int32_t>(row * nx_ + col));
        place(GrainShape::single);
    }
}

// Places shape `shape` over the free site (row, col) in its snuggest placement (the best
// snugness; ties go to the first in a random order). False if no placement fits.
bool GougeTiler::place_best(int row, int col, int shape) {
    const auto& options = placements_[shape];
    order_.resize(options.size());
    for (std::size_t k = 0; k < order_.size(); ++k) order_[k] = k;
    for (std::size_t k = order_.size() - 1; k > 0; --k)
        std::swap(order_[k], order_[static_cast<std::size_t>(rng_.below(static_cast<int>(k) + 1))]);
    int best_score = std::numeric_limits<int>::min();
    std::size_t best = 0;
    for (std::size_t t : order_) {
        if (!fits(row, col, options[t])) continue;
        const int score = snugness();
        if (score > best_score) {
            best_score = score;
            best = t;
        }
    }
    if (best_score == std::numeric_limits<int>::min()) return false;
    fits(row, col, options[best]);
    place(static_cast<GrainShape>(shape));
    return true;
}

// Whether `shape` placed with its origin on (row, col) covers only open sites; its sites are
// left in cells_.
bool GougeTiler::fits(int row, int col, const std::vector<Axial>& shape) {
    cells_.clear();
    const int q0 = col - row / 2;
    for (const Axial& a : shape) {
        const std::int32_t s = site_of(row + a.r, q0 + a.q);
        if (!open_site(s)) return false;
        for (std::int32_t c : cells_)
            if (c == s) return false;  // a shape wider than the periodic length
        cells_.push_back(s);
    }
    return true;
}

// How well the placement in cells_ fits its surroundings: +1 per neighbouring site that is
// not a free gouge site (taken, or outside the gouge), -8 per free neighbour the placement
// would leave with at most one free neighbour of its own (a hole no grain can fill).
int GougeTiler::snugness() const {
    static constexpr Axial kNeighbours[6] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, -1}, {-1, 1}};
    int score = 0;
    for (std::int32_t c : cells_) {
        for (const Axial& d : kNeighbours) {
            const std::int32_t nb = neighbour(c, d);
            if (!is_free(nb)) {
                if (std::find(cells_.begin(), cells_.end(), nb) == cells_.end()) ++score;
                continue;
            }
            int free_around = 0;
            for (const Axial& e : kNeighbours) free_around += is_free(neighbour(nb, e)) ? 1 : 0;
            if (free_around <= 1) score -= 8;
        }
    }
    return score;
}

// A new grain of `shape` over the sites in cells_.
void GougeTiler::place(GrainShape shape) {
    const auto id = static_cast<std::int32_t>(m_.grains.size());
    for (std::int32_t c : cells_) m_.grain[static_cast<std::size_t>(c)] = id;
    m_.grains.push_back({shape});
}

std::int32_t GougeTiler::site_of(int row, int q) const {
    if (row < 0 || row >= m_.nrows) return -1;
    const int col = ((q + row / 2) % nx_ + nx_) % nx_;
    return row * nx_ + col;
}

std::int32_t GougeTiler::neighbour(std::int32_t site, const Axial& d) const {
    const int row = site / nx_, q = site % nx_ - row / 2;
    return site_of(row + d.r, q + d.q);
}

bool GougeTiler::open_site(std::int32_t s) const {
    return s >= 0 && m_.region[static_cast<std::size_t>(s)] == Region::gouge &&
           m_.grain[static_cast<std::size_t>(s)] < 0;
}

bool GougeTiler::is_free(std::int32_t site) const {
    return open_site(site) && std::find(cells_.begin(), cells_.end(), site) == cells_.end();
}

void tile_gouge(Model& m, const Params& p) {
    GougeTiler(m, p).tile();
}

// The bond class of two neighbouring sites, or -1 for no bond (across the fault, or a class
// whose r_break is "unbonded").
int pair_class(const Model& m, std::size_t a, std::size_t b) {
    const Region ra = m.region[a], rb = m.region[b];
    int cls = -1;
    if (ra == Region::gouge && rb == Region::gouge)
        cls = m.grain[a] == m.grain[b] ? kBondGrain : kBondBetweenGrains;
    else if (ra == Region::gouge || rb == Region::gouge)
        cls = kBondGougeBlock;
    else if (ra == rb)
        cls = kBondBlock;
    if (cls >= 0 && m.r_break_of_class[static_cast<std::size_t>(cls)] == kUnbonded) cls = -1;
    return cls;
}

// Positions of the regular lattice (docs/MODEL.md, "Units and interactions") and the plate kinds;
// regions are set by the caller, then bond_lattice() bonds every pair of neighbours its classes
// allow.
std::vector<double> lattice_positions(Model& m, const LatticeSpec& spec, std::vector<double>& z) {
    const int nx = spec.nx;
    if (nx < 3 || spec.nrows < 2) throw std::invalid_argument("lattice too small");
    m.nx = nx;
    m.nrows = spec.nrows;
    m.n = nx * m.nrows;
    m.periodic_x = spec.periodic_x;
    m.length_x = spec.periodic_x ? nx * m.r0 : 0.0;
    m.row_spacing = std::sqrt(3.0) / 2.0 * m.r0;
    const auto n = static_cast<std::size_t>(m.n);
    std::vector<double> x(n);
    z.assign(n, 0.0);
    m.kind.assign(n, ParticleKind::free);
    m.open_face.assign(n, 0);
    m.region.assign(n, Region::lower_block);
    m.grain.assign(n, -1);
    for (int r = 0; r < m.nrows; ++r) {
        for (int c = 0; c < nx; ++c) {
            const auto q = static_cast<std::size_t>(r * nx + c);
            x[q] = (c + 0.5 * (r % 2)) * m.r0;
            z[q] = r * m.row_spacing;
            if (spec.plates && r == 0) m.kind[q] = ParticleKind::bottom_plate;
            if (spec.plates && r == m.nrows - 1) m.kind[q] = ParticleKind::top_plate;
        }
    }
    return x;
}

void bond_lattice(Model& m) {
    const int nx = m.nx;
    auto id = [nx](int row, int col) { return row * nx + ((col % nx) + nx) % nx; };
    auto add = [&](int a, int b, int cls) {
        m.bonds.push_back({std::min(a, b), std::max(a, b), static_cast<std::uint8_t>(cls)});
    };
    std::vector<std::uint8_t> face(static_cast<std::size_t>(m.n), 0);
    auto link = [&](int a, int b) {
        if (m.region[static_cast<std::size_t>(a)] != m.region[static_cast<std::size_t>(b)]) {
            face[static_cast<std::size_t>(a)] = 1;
            face[static_cast<std::size_t>(b)] = 1;
        }
        const int cls = pair_class(m, static_cast<std::size_t>(a), static_cast<std::size_t>(b));
        if (cls >= 0) {
            add(a, b, cls);
        } else {  // lattice neighbours, not bonded: both can touch unbonded from the start
            m.open_face[static_cast<std::size_t>(a)] = 1;
            m.open_face[static_cast<std::size_t>(b)] = 1;
        }
    };
    m.bonds.clear();
    for (int r = 0; r < m.nrows; ++r) {
        for (int c = 0; c < nx; ++c) {
            const int a = id(r, c);
            if (m.periodic_x || c + 1 < nx) link(a, id(r, c + 1));  // along the row
            if (r + 1 == m.nrows) continue;
            // The row above is shifted by +r0/2 when r is even: its neighbours are columns
            // c-1 and c; when r is odd they are c and c+1.
            const int c0 = (r % 2 == 0) ? c - 1 : c;
            for (int cc : {c0, c0 + 1}) {
                if (!m.periodic_x && (cc < 0 || cc >= nx)) continue;
                link(a, id(r + 1, cc));
            }
        }
    }
    std::sort(m.bonds.begin(), m.bonds.end(),
              [](const Bond& u, const Bond& v) { return u.i != v.i ? u.i < v.i : u.j < v.j; });
    // The fault's faces: free block particles with a lattice neighbour in another region.
    m.lower_face.clear();
    m.upper_face.clear();
    for (std::int32_t p = 0; p < m.n; ++p) {
        const auto q = static_cast<std::size_t>(p);
        if (!face[q] || m.kind[q] != ParticleKind::free) continue;
        if (m.region[q] == Region::lower_block) m.lower_face.push_back(p);
        if (m.region[q] == Region::upper_block) m.upper_face.push_back(p);
    }
}

}  // namespace

Scene build_two_blocks(const Params& p) {
    const GeometryParams& g = p.geometry;
    Scene sc;
    Model& m = sc.model;
    set_material(m, p);
    LatticeSpec spec;
    spec.nx = g.nx;
    spec.nrows = 2 * g.block_rows + g.gouge.rows;
    std::vector<double> z;
    std::vector<double> x = lattice_positions(m, spec, z);
    // The interfaces: the lower block's top and the upper block's bottom, each a row boundary
    // (flat) plus its profile. Without gouge they coincide: one fault, one profile.
    const double rs = m.row_spacing;
    const double lower_line = (g.block_rows - 0.5) * rs;
    const double upper_line = (g.block_rows + g.gouge.rows - 0.5) * rs;
    const bool gouge = g.gouge.rows > 0;
    m.fault_profile_lower = rough_profile(g.nx, g.fault.amplitude, g.fault.correlation_length,
                                          g.seed, gouge ? "fault.lower" : "fault");
    m.fault_profile_upper = gouge ? rough_profile(g.nx, g.fault.amplitude,
                                                  g.fault.correlation_length, g.seed, "fault.upper")
                                  : m.fault_profile_lower;
    for (std::size_t q = 0; q < x.size(); ++q) {
        const double lo = lower_line + profile_at(m.fault_profile_lower, x[q]);
        const double hi = upper_line + profile_at(m.fault_profile_upper, x[q]);
        // Where the interfaces cross (a thin gouge, a large amplitude) the blocks meet directly
        // and are not bonded to each other.
        m.region[q] = z[q] < lo ? Region::lower_block
                                : (z[q] > hi || !gouge ? Region::upper_block : Region::gouge);
        // The plates and the rows next to them stay in their blocks (checked when loading).
        const bool plate = m.kind[q] != ParticleKind::free;
        if (plate && m.region[q] != (z[q] < lower_line ? Region::lower_block : Region::upper_block))
            throw std::invalid_argument("the fault profile reaches a driving plate");
    }
    if (gouge) tile_gouge(m, p);
    bond_lattice(m);  // topology from the ordered lattice: the jitter moves, it never rebonds
    if (gouge && g.gouge.jitter > 0.0) {
        // Rigid shifts per grain (its inner bonds stay at rest length), one draw pair per
        // grain in tiling order from their own stream.
        Stream rng(g.seed, "gouge.jitter");
        std::vector<double> dx(m.grains.size()), dz(m.grains.size());
        for (std::size_t k = 0; k < m.grains.size(); ++k) {
            dx[k] = (2.0 * rng.uniform() - 1.0) * g.gouge.jitter;
            dz[k] = (2.0 * rng.uniform() - 1.0) * g.gouge.jitter;
        }
        for (std::size_t q = 0; q < x.size(); ++q) {
            if (m.grain[q] < 0) continue;
            const auto k = static_cast<std::size_t>(m.grain[q]);
            x[q] += dx[k];
            if (x[q] < 0.0) x[q] += m.length_x;
            if (x[q] >= m.length_x) x[q] -= m.length_x;
            z[q] += dz[k];
        }
    }
    finish_topology(m);
    sc.state = initial_state(m, std::move(x), std::move(z));
    return sc;
}

Scene build_lattice(const Params& p, const LatticeSpec& spec) {
    Scene sc;
    Model& m = sc.model;
    set_material(m, p);
    std::vector<double> z;
    std::vector<double> x = lattice_positions(m, spec, z);
    if (spec.fault_row > 0)
        for (std::size_t q = 0; q < x.size(); ++q)
            if (static_cast<int>(q) / m.nx >= spec.fault_row) m.region[q] = Region::upper_block;
    bond_lattice(m);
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
    m.region.assign(static_cast<std::size_t>(m.n), Region::lower_block);
    m.grain.assign(static_cast<std::size_t>(m.n), -1);
    m.bonds = std::move(bonds);
    finish_topology(m);
    sc.state = initial_state(m, std::move(x), std::move(z));
    return sc;
}

}  // namespace lsm
