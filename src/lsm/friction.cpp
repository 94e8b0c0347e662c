#include "lsm/friction.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "lsm/contacts.hpp"
#include "lsm/parallel.hpp"

namespace lsm {

void align_pair_memory(const std::vector<Contact>& contacts, FrictionPairs& memory,
                       FrictionPairs& scratch) {
    scratch.key.resize(contacts.size());
    scratch.state.resize(contacts.size());
    scratch.accel.resize(contacts.size());
    scratch.shear.resize(contacts.size());
    std::size_t old = 0;
    for (std::size_t k = 0; k < contacts.size(); ++k) {
        const std::uint64_t key = pair_key(contacts[k].i, contacts[k].j);
        while (old < memory.key.size() && memory.key[old] < key) ++old;  // both sorted
        scratch.key[k] = key;
        if (old < memory.key.size() && memory.key[old] == key) {
            scratch.state[k] = memory.state[old];
            scratch.accel[k] = memory.accel[old];
            scratch.shear[k] = memory.shear[old];
        } else {
            scratch.state[k] = static_cast<std::uint8_t>(PairState::dynamic);
            scratch.accel[k] = 0.0;
            scratch.shear[k] = 0.0;
        }
    }
    std::swap(memory, scratch);
}

bool update_coupling_pattern(const std::vector<Contact>& contacts, ContactCoupling& g) {
    const std::size_t n = contacts.size();
    bool same = g.pattern_keys.size() == n;
    for (std::size_t k = 0; same && k < n; ++k)
        same = g.pattern_keys[k] == pair_key(contacts[k].i, contacts[k].j);
    if (same) return false;
    g.n = static_cast<int>(n);
    g.pattern_keys.resize(n);
    for (std::size_t k = 0; k < n; ++k) g.pattern_keys[k] = pair_key(contacts[k].i, contacts[k].j);

    // Pairs of each particle (CSR, pairs ascending): pairs sharing a particle couple. Built by
    // counting, and each column below by merging the two sorted lists of its pair's particles,
    // so no sort at all (a sort of all entries was 5 % of a gouge run). Scratch kept in g.
    std::int32_t particles = 0;
    for (const Contact& c : contacts) particles = std::max(particles, std::max(c.i, c.j) + 1);
    std::vector<int>& first = g.scratch_first;
    first.assign(static_cast<std::size_t>(particles) + 1, 0);
    for (const Contact& c : contacts) {
        ++first[static_cast<std::size_t>(c.i) + 1];
        ++first[static_cast<std::size_t>(c.j) + 1];
    }
    for (std::size_t p = 0; p + 1 < first.size(); ++p) first[p + 1] += first[p];
    std::vector<int>& pairs_of = g.scratch_pairs_of;
    std::vector<int>& fill = g.scratch_fill;
    pairs_of.resize(2 * n);
    fill.assign(first.begin(), first.end() - 1);
    for (std::size_t k = 0; k < n; ++k) {
        pairs_of[static_cast<std::size_t>(fill[static_cast<std::size_t>(contacts[k].i)]++)] =
            static_cast<int>(k);
        pairs_of[static_cast<std::size_t>(fill[static_cast<std::size_t>(contacts[k].j)]++)] =
            static_cast<int>(k);
    }
    // Column k: the diagonal and every other pair of either particle, in row order. Two
    // distinct pairs share at most one particle, so the two lists have only k in common.
    g.col_begin.assign(n + 1, 0);
    g.row.clear();
    g.entry_particle.clear();
    g.diag.assign(n, -1);
    for (std::size_t k = 0; k < n; ++k) {
        const std::int32_t pi = contacts[k].i, pj = contacts[k].j;
        int a = first[static_cast<std::size_t>(pi)], ae = first[static_cast<std::size_t>(pi) + 1];
        int b = first[static_cast<std::size_t>(pj)], be = first[static_cast<std::size_t>(pj) + 1];
        while (a < ae || b < be) {
            const int ra = a < ae ? pairs_of[static_cast<std::size_t>(a)] : INT32_MAX;
            const int rb = b < be ? pairs_of[static_cast<std::size_t>(b)] : INT32_MAX;
            if (ra == rb) {  // the diagonal
                g.diag[k] = static_cast<int>(g.row.size());
                g.row.push_back(ra);
                g.entry_particle.push_back(-1);
                ++a;
                ++b;
            } else if (ra < rb) {
                g.row.push_back(ra);
                g.entry_particle.push_back(pi);
                ++a;
            } else {
                g.row.push_back(rb);
                g.entry_particle.push_back(pj);
                ++b;
            }
        }
        g.col_begin[k + 1] = static_cast<int>(g.row.size());
    }
    g.value.assign(g.row.size(), 0.0);
    return true;
}

void compute_coupling_values(const std::vector<Contact>& contacts, const HalfStep& hs,
                             ContactCoupling& g) {
    const auto column = [&](int p) {
        const Contact& cp = contacts[static_cast<std::size_t>(p)];
        for (int q = g.col_begin[static_cast<std::size_t>(p)];
             q < g.col_begin[static_cast<std::size_t>(p) + 1]; ++q) {
            const std::int32_t k = g.entry_particle[static_cast<std::size_t>(q)];
            if (k < 0) {  // diagonal: both particles, t . t = 1
                g.value[static_cast<std::size_t>(q)] =
                    hs.h * (hs.response[cp.i] + hs.response[cp.j]);
                continue;
            }
            const Contact& cr =
                contacts[static_cast<std::size_t>(g.row[static_cast<std::size_t>(q)])];
            const double s_col = (k == cp.i) ? 1.0 : -1.0;
            const double s_row = (k == cr.i) ? 1.0 : -1.0;
            g.value[static_cast<std::size_t>(q)] =
                hs.h * hs.response[k] * s_col * s_row * (cp.tx * cr.tx + cp.tz * cr.tz);
        }
    };
    // Columns are independent: on the threads for large systems (the same values); below the
    // threshold no OpenMP region is entered.
    if (g.n >= parallel_min_pairs()) {
#pragma omp parallel for schedule(static)
        for (int p = 0; p < g.n; ++p) column(p);
    } else {
        for (int p = 0; p < g.n; ++p) column(p);
    }
}

void pair_slips(const std::vector<Contact>& contacts, const HalfStep& hs, std::vector<double>& w0,
                std::vector<double>& wfree) {
    w0.resize(contacts.size());
    wfree.resize(contacts.size());
    const auto n = static_cast<std::int64_t>(contacts.size());
    parallel_for_if(n, parallel_min_pairs(), [&](std::int64_t i) {
        const auto k = static_cast<std::size_t>(i);
        const Contact& c = contacts[k];
        w0[k] = (hs.vx_start[c.i] - hs.vx_start[c.j]) * c.tx +
                (hs.vz_start[c.i] - hs.vz_start[c.j]) * c.tz;
        wfree[k] =
            (hs.vx_free[c.i] - hs.vx_free[c.j]) * c.tx + (hs.vz_free[c.i] - hs.vz_free[c.j]) * c.tz;
    });
}

void end_slips(const ContactCoupling& g, const std::vector<double>& wfree,
               const std::vector<double>& f, std::vector<double>& w) {
    w = wfree;
    for (int p = 0; p < g.n; ++p) {
        const double fp = f[static_cast<std::size_t>(p)];
        if (fp == 0.0) continue;
        for (int q = g.col_begin[static_cast<std::size_t>(p)];
             q < g.col_begin[static_cast<std::size_t>(p) + 1]; ++q)
            w[static_cast<std::size_t>(g.row[static_cast<std::size_t>(q)])] +=
                g.value[static_cast<std::size_t>(q)] * fp;
    }
}

namespace {

double sign_of(double v) {
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}

void no_bounce(FrictionOutput& out, std::size_t n) {
    out.tau_reverse.assign(n, std::numeric_limits<double>::quiet_NaN());
}

// `none`: unbonded pairs repel but never rub; no solve, no heat.
class NoFriction final : public FrictionSolver {
  public:
    FrictionMethod method() const override { return FrictionMethod::none; }
    void solve(const Model&, const std::vector<Contact>& contacts, const HalfStep&, FrictionPairs&,
               FrictionCounters&, FrictionOutput& out) override {
        out.f.assign(contacts.size(), 0.0);
        no_bounce(out, contacts.size());
    }
};

// `iterative` (Eqs. 27-31): each pair solved alone for the acceleration that stops its slip
// by the end of the half step, the others held at their last values (Jacobi sweeps from
// f = 0), capped at the dynamic value opposing the start slip. The paper shows this does not
// converge where pairs interact; we count sweeps, state flips and non-convergence honestly.
class IterativeFriction final : public FrictionSolver {
  public:
    explicit IterativeFriction(const IterativeParams& p) : params_(p) {}
    FrictionMethod method() const override { return FrictionMethod::iterative; }
    void solve(const Model&, const std::vector<Contact>& contacts, const HalfStep& hs,
               FrictionPairs& memory, FrictionCounters& cnt, FrictionOutput& out) override {
        const std::size_t n = contacts.size();
        update_coupling_pattern(contacts, g_);
        compute_coupling_values(contacts, hs, g_);
        pair_slips(contacts, hs, w0_, wfree_);
        out.f.assign(n, 0.0);
        no_bounce(out, n);
        next_.assign(n, 0.0);
        dyn_.assign(n, 0);
        double amax = 0.0;
        for (const Contact& c : contacts) amax = std::max(amax, c.a_dyn);
        bool converged = false;
        for (int it = 1; it <= params_.max_iterations && !converged; ++it) {
            ++cnt.iterations;
            end_slips(g_, wfree_, out.f, w_);
            double change = 0.0;
            for (std::size_t p = 0; p < n; ++p) {
                const double gpp = g_.value[static_cast<std::size_t>(g_.diag[p])];
                if (gpp <= 0.0) continue;
                // Eq. 29: the others' friction is "external": r = w_end without this pair's f.
                const double r = w_[p] - gpp * out.f[p];
                const double fs = -r / gpp;
                const double ad = contacts[p].a_dyn;
                std::uint8_t d = 0;
                double fn = fs;
                if (std::abs(fs) > ad) {  // Eq. 31: dynamic, opposing the start slip
                    const double dir = w0_[p] != 0.0 ? -sign_of(w0_[p]) : sign_of(fs);
                    fn = dir * ad;
                    d = 1;
                }
                if (it > 1 && d != dyn_[p]) ++cnt.oscillations;
                dyn_[p] = d;
                next_[p] = fn;
                change = std::max(change, std::abs(fn - out.f[p]));
            }
            std::swap(out.f, next_);
            converged = change <= 1e-14 * std::max(amax, 1e-300);
        }
        if (!converged) ++cnt.unconverged;  // f is already within the cap and opposes slip
        end_slips(g_, wfree_, out.f, w_);
        for (std::size_t p = 0; p < n; ++p) {
            memory.state[p] =
                static_cast<std::uint8_t>(dyn_[p] ? PairState::dynamic : PairState::static_);
            memory.accel[p] = out.f[p];
            if (dyn_[p])
                ++cnt.sliding_pairs;
            else {
                ++cnt.static_pairs;
                cnt.max_slip_residual = std::max(cnt.max_slip_residual, std::abs(w_[p]));
            }
        }
    }

  private:
    IterativeParams params_;
    ContactCoupling g_;
    std::vector<double> w0_, wfree_, w_, next_;
    std::vector<std::uint8_t> dyn_;
};

// `cundall` (Eqs. 32-37): an incremental shear spring K_s per pair, loaded by the slip at the
// start of each half step, applied capped at the dynamic value; the stored force is capped
// too (the spring slides once it reaches mu N), our reading of "capped at the dynamic value".
class CundallFriction final : public FrictionSolver {
  public:
    explicit CundallFriction(const CundallParams& p) : params_(p) {}
    FrictionMethod method() const override { return FrictionMethod::cundall; }
    void solve(const Model& m, const std::vector<Contact>& contacts, const HalfStep& hs,
               FrictionPairs& memory, FrictionCounters& cnt, FrictionOutput& out) override {
        const std::size_t n = contacts.size();
        out.f.assign(n, 0.0);
        no_bounce(out, n);
        if (hs.h > cundall_max_half_step(params_.ks, params_.c, m.mass))
            ++cnt.cundall_dt_violations;
        for (std::size_t p = 0; p < n; ++p) {
            const Contact& c = contacts[p];
            const double w0 = (hs.vx_start[c.i] - hs.vx_start[c.j]) * c.tx +
                              (hs.vz_start[c.i] - hs.vz_start[c.j]) * c.tz;
            double Fs = memory.shear[p] - params_.ks * hs.h * w0;  // Eqs. 32-34
            double a = Fs / m.mass;                                // Eq. 37
            const bool sliding = std::abs(a) > c.a_dyn;            // Eq. 36
            if (sliding) {
                a = sign_of(a) * c.a_dyn;
                Fs = m.mass * a;
            }
            memory.shear[p] = Fs;
            memory.accel[p] = a;
            memory.state[p] =
                static_cast<std::uint8_t>(sliding ? PairState::dynamic : PairState::static_);
            if (sliding)
                ++cnt.sliding_pairs;
            else
                ++cnt.static_pairs;
            out.f[p] = a;
        }
    }

  private:
    CundallParams params_;
};

}  // namespace

std::unique_ptr<FrictionSolver> make_friction_solver(const Model& m) {
    switch (m.params.friction.method) {
        case FrictionMethod::none:
            return std::make_unique<NoFriction>();
        case FrictionMethod::iterative:
            return std::make_unique<IterativeFriction>(m.params.friction.iterative);
        case FrictionMethod::cundall:
            return std::make_unique<CundallFriction>(m.params.friction.cundall);
        case FrictionMethod::lsm:
            return make_lsm_solver(m);
    }
    throw std::invalid_argument("unknown friction method");
}

}  // namespace lsm
