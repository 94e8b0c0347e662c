#include "lsm/stability.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "lsm/contacts.hpp"
#include "lsm/lattice.hpp"
#include "lsm/workspace.hpp"

namespace lsm {
namespace {

// Relative gap below which an unbonded pair counts as touching (see Operator).
constexpr double kTouching = 1e-9;

// The stiffness of one pair at separation (dx, dz): the 2x2 symmetric H of the header, plus
// an optional spring ks along the tangent (cundall).
struct PairStiffness {
    std::int32_t i = 0, j = 0;
    double xx = 0.0, xz = 0.0, zz = 0.0;
};

PairStiffness pair_stiffness(std::int32_t i, std::int32_t j, double dx, double dz, double k,
                             double r0, double ks) {
    const double r = std::sqrt(dx * dx + dz * dz);
    const double ex = dx / r, ez = dz / r;
    const double t = k * (1.0 - r0 / r);  // tension / r across the pair (< 0 compressed)
    // k e e' + t (I - e e') + ks (perp e)(perp e)', perp e = (-ez, ex)
    PairStiffness h;
    h.i = i;
    h.j = j;
    h.xx = k * ex * ex + (t + ks) * ez * ez;
    h.xz = (k - t - ks) * ex * ez;
    h.zz = k * ez * ez + (t + ks) * ex * ex;
    return h;
}

// splitmix64: the start vector's stream.
std::uint64_t splitmix64(std::uint64_t& state) {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// Sums in a fixed order (blocks of 8 interleaved accumulators), independent of threads.
double dot(const std::vector<double>& a, const std::vector<double>& b) {
    double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    const std::size_t n = a.size();
    std::size_t p = 0;
    for (; p + 8 <= n; p += 8)
        for (std::size_t l = 0; l < 8; ++l) acc[l] += a[p + l] * b[p + l];
    for (std::size_t l = 0; p < n; ++p, ++l) acc[l] += a[p] * b[p];
    return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
}

// The linearised system: u = (ux_0, uz_0, ux_1, uz_1, ...), restricted by the plates.
class Operator {
  public:
    Operator(const Model& m, const State& s, bool cundall_springs) : m_(m) {
        const double ks = cundall_springs && m.params.friction.method == FrictionMethod::cundall
                              ? m.params.friction.cundall.ks
                              : 0.0;
        for (std::size_t b = 0; b < m.bonds.size(); ++b) {
            if (s.bond_broken[b]) continue;
            const auto i = m.bonds[b].i, j = m.bonds[b].j;
            const double dx =
                min_image(m, s.x[static_cast<std::size_t>(i)] - s.x[static_cast<std::size_t>(j)]);
            const double dz = s.z[static_cast<std::size_t>(i)] - s.z[static_cast<std::size_t>(j)];
            pairs_.push_back(pair_stiffness(i, j, dx, dz, m.k, m.r0, 0.0));
        }
        bonds_ = static_cast<std::int64_t>(pairs_.size());
        // Unbonded pairs: the stepper's candidate search (on a scratch Workspace of our own),
        // keeping the pairs closer than r0 (1 + kTouching): those at r0 to round-off (the
        // flat fault's faces at the start) repel as soon as a vibration closes them.
        Workspace ws;
        update_contacts(m, s, ws);
        const double touching = m.r0 * (1.0 + kTouching);
        for (const std::uint64_t key : ws.candidates) {
            const auto i = static_cast<std::int32_t>(key >> 32);
            const auto j = static_cast<std::int32_t>(key & 0xffffffffu);
            const double dx =
                min_image(m, s.x[static_cast<std::size_t>(i)] - s.x[static_cast<std::size_t>(j)]);
            const double dz = s.z[static_cast<std::size_t>(i)] - s.z[static_cast<std::size_t>(j)];
            if (!(dx * dx + dz * dz < touching * touching)) continue;
            pairs_.push_back(pair_stiffness(i, j, dx, dz, m.k, m.r0, m.mu() > 0 ? ks : 0.0));
            ++contacts_;
        }
        // Rigid plates (stepper.cpp, plate_accelerations): with both plates present each
        // moves as one body in z; otherwise the plate rows do not move at all.
        plates_ = !m.top_plate.empty() && !m.bottom_plate.empty();
        symmetric_ = m.params.loading.mode == LoadMode::symmetric;
    }

    std::int64_t bonds() const { return bonds_; }
    std::int64_t contacts() const { return contacts_; }
    std::size_t size() const { return 2 * static_cast<std::size_t>(m_.n); }

    // Projects u onto the admissible displacements (orthogonally: the mass is uniform).
    void project(std::vector<double>& u) const {
        auto zero_x = [&](const std::vector<std::int32_t>& plate) {
            for (std::int32_t p : plate) u[2 * static_cast<std::size_t>(p)] = 0.0;
        };
        auto mean_z = [&](const std::vector<std::int32_t>& plate) {
            double sum = 0.0;
            for (std::int32_t p : plate) sum += u[2 * static_cast<std::size_t>(p) + 1];
            return plate.empty() ? 0.0 : sum / static_cast<double>(plate.size());
        };
        auto set_z = [&](const std::vector<std::int32_t>& plate, double v) {
            for (std::int32_t p : plate) u[2 * static_cast<std::size_t>(p) + 1] = v;
        };
        zero_x(m_.top_plate);
        zero_x(m_.bottom_plate);
        if (!plates_) {
            set_z(m_.top_plate, 0.0);
            set_z(m_.bottom_plate, 0.0);
        } else if (symmetric_) {  // Eq. 81: the plates move by +-Y
            const double y = 0.5 * (mean_z(m_.top_plate) - mean_z(m_.bottom_plate));
            set_z(m_.top_plate, y);
            set_z(m_.bottom_plate, -y);
        } else {  // Eq. 82: each plate on its own
            set_z(m_.top_plate, mean_z(m_.top_plate));
            set_z(m_.bottom_plate, mean_z(m_.bottom_plate));
        }
    }

    // y = P M^-1 K u for an admissible u.
    void apply(const std::vector<double>& u, std::vector<double>& y) const {
        std::fill(y.begin(), y.end(), 0.0);
        for (const PairStiffness& h : pairs_) {
            const auto i = 2 * static_cast<std::size_t>(h.i), j = 2 * static_cast<std::size_t>(h.j);
            const double dx = u[i] - u[j], dz = u[i + 1] - u[j + 1];
            const double fx = h.xx * dx + h.xz * dz, fz = h.xz * dx + h.zz * dz;
            y[i] += fx;
            y[i + 1] += fz;
            y[j] -= fx;
            y[j + 1] -= fz;
        }
        const double inv_m = 1.0 / m_.mass;
        for (double& v : y) v *= inv_m;
        project(y);
    }

  private:
    const Model& m_;
    std::vector<PairStiffness> pairs_;
    std::int64_t bonds_ = 0, contacts_ = 0;
    bool plates_ = false, symmetric_ = false;
};

double largest_ritz_value(const std::vector<double>& alpha, const std::vector<double>& beta) {
    const auto n = static_cast<Eigen::Index>(alpha.size());
    Eigen::VectorXd d(n), e(std::max<Eigen::Index>(n - 1, 1));
    for (Eigen::Index q = 0; q < n; ++q) d[q] = alpha[static_cast<std::size_t>(q)];
    for (Eigen::Index q = 0; q + 1 < n; ++q) e[q] = beta[static_cast<std::size_t>(q)];
    if (n == 1) return d[0];
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es;
    es.computeFromTridiagonal(d, e.head(n - 1), Eigen::EigenvaluesOnly);
    return es.eigenvalues()[n - 1];
}

}  // namespace

StabilityEstimate estimate_stability(const Model& m, const State& s, const StabilityOptions& opt) {
    const Operator A(m, s, opt.cundall_springs);
    StabilityEstimate est;
    est.bonds = A.bonds();
    est.contacts = A.contacts();
    const std::size_t n = A.size();
    std::vector<double> v(n), v_prev(n, 0.0), w(n);
    std::uint64_t rng = opt.seed;
    for (double& x : v)
        x = static_cast<double>(splitmix64(rng) >> 11) * 0x1.0p-53 * 2.0 - 1.0;  // [-1, 1)
    A.project(v);
    double norm = std::sqrt(dot(v, v));
    if (!(norm > 0.0)) return est;  // nothing can move
    for (double& x : v) x /= norm;

    std::vector<double> alpha, beta;
    double beta_prev = 0.0, lambda = 0.0, lambda_checked = 0.0;
    const int max_it = std::max(1, opt.max_iterations);
    const int every = std::max(1, opt.check_every);
    for (int it = 1; it <= max_it; ++it) {
        A.apply(v, w);
        const double a = dot(v, w);
        for (std::size_t q = 0; q < n; ++q) w[q] = w[q] - a * v[q] - beta_prev * v_prev[q];
        A.project(w);  // keeps the recurrence inside the admissible subspace (round-off)
        const double b = std::sqrt(dot(w, w));
        alpha.push_back(a);
        est.iterations = it;
        const bool last = it == max_it || !(b > 0.0);
        if (it % every == 0 || last) {
            lambda = largest_ritz_value(alpha, beta);
            est.change = lambda_checked > 0.0 ? std::abs(lambda - lambda_checked) / lambda : 1.0;
            lambda_checked = lambda;
            if (est.change < opt.tolerance || last) break;
        }
        beta.push_back(b);
        for (std::size_t q = 0; q < n; ++q) {
            v_prev[q] = v[q];
            v[q] = w[q] / b;
        }
        beta_prev = b;
    }
    if (lambda > 0.0) {
        est.omega_max = std::sqrt(lambda);
        est.dt_limit = 2.0 / est.omega_max;
    }
    return est;
}

State strained_state(const Model& m, const State& s, double exx, double ezz, double exz) {
    if (m.periodic_x && exx != 0.0)
        throw std::invalid_argument("strained_state: a periodic lattice keeps its period (exx 0)");
    State out = s;
    double z_base = s.z.empty() ? 0.0 : s.z[0];
    for (double zv : s.z) z_base = std::min(z_base, zv);
    for (std::size_t p = 0; p < s.x.size(); ++p) {
        const double zr = s.z[p] - z_base;
        double x = s.x[p] + exx * s.x[p] + exz * zr;
        if (m.periodic_x) {
            x = std::fmod(x, m.length_x);
            if (x < 0.0) x += m.length_x;
            if (x >= m.length_x) x -= m.length_x;
        }
        out.x[p] = x;
        out.z[p] = s.z[p] + ezz * zr;
    }
    return out;
}

}  // namespace lsm
