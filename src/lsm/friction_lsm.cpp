// `lsm` friction (Eqs. 39-66, Tables II-IV) solved as what one half step is (docs/MODEL.md,
// "Friction"): with bouncing pairs set aside, the box-constrained convex QP
//     min 1/2 f'Gf + w_free'f   subject to |f_p| <= a_d,p,
// whose optimality conditions are the implicit Coulomb law at the end of the half step:
//   |f_p| < a_d  =>  w_end,p = 0          (static / stopping pairs, Eq. 41)
//   f_p = -a_d   =>  w_end,p >= 0,  f_p = +a_d => w_end,p <= 0   (dynamic / starting)
// with w_end = w_free + G f. The paper's Newton iteration on q(a_s) = 0 (Eq. 49) for a fixed
// state set, inside the state-update loop (Table III), is a primal-dual active-set method on
// this QP; we run that method (Newton on the free set, sets updated from y = f - w/G_pp) with
// the SPD system factored by the connected components of the free pairs (BlockSpd: dense
// Cholesky for small ones, a sparse LDL' (AMD ordering) for large ones; LU with pivoting, KLU, only
// if D is not safely positive); after a solve's first Newton step only what changed is redone. G is
// never assembled: end slips go through the particles (PairGraph, sparse_spd.hpp), and G's
// entries are computed only inside the free pairs' components, where a factor needs them.
// G is singular where loops of contacts make tangential constraints redundant (the paper's
// "numerically irregular" Jacobian); end velocities are still unique, so a tiny diagonal
// shift (1e-12 of the largest diagonal) makes the factorization safe without moving w_end by
// more than ~1e-12 of a slip increment. Should the active-set loop cycle, projected
// Gauss-Seidel, which converges for any symmetric PSD G with positive diagonal, finishes the
// solve. Only if that fails too is the paper's fallback applied, and counted.
//
// Bouncing pairs (slip reverses inside the half step, Eqs. 39-48): the true friction opposes
// the start slip until the reversal instant tau', then the reversed slip; the effective
// constant acceleration is f = s0 a_d (1 - 2 tau'/h) (Eq. 66), with tau' from the
// pre-reversal slope. These pairs are held fixed while the QP is re-solved for the others,
// and the loop repeats until the bouncing set and their tau' settle (Table III).
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "lsm/contacts.hpp"
#include "lsm/friction.hpp"
#include "lsm/parallel.hpp"
#include "lsm/sparse_spd.hpp"

namespace lsm {
namespace {

// A pair's role in the Newton system: free (f an unknown), bound at +a_d or -a_d, or held (f
// set and not solved for: both ends immovable to friction, or a bouncing pair at its a_d).
enum Kind : std::uint8_t { kFree = 0, kUpper = 1, kLower = 2, kHeld = 3 };

double clip(double v, double lim) {
    return std::max(-lim, std::min(lim, v));
}
double sign_of(double v) {
    return v > 0.0 ? 1.0 : (v < 0.0 ? -1.0 : 0.0);
}
bool same_bits(double a, double b) {
    return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// Adds the seconds of its scope to `into` (FrictionPhaseSeconds; two clock reads, ~50 ns).
class PhaseTimer {
  public:
    explicit PhaseTimer(double& into) : into_(into), t0_(std::chrono::steady_clock::now()) {}
    ~PhaseTimer() {
        into_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    }
    PhaseTimer(const PhaseTimer&) = delete;
    PhaseTimer& operator=(const PhaseTimer&) = delete;

  private:
    double& into_;
    std::chrono::steady_clock::time_point t0_;
};
// fn() with its seconds added to `into`.
template <class Fn>
decltype(auto) timed(double& into, Fn&& fn) {
    const PhaseTimer timer(into);
    return fn();
}

class LsmFriction final : public FrictionSolver {
  public:
    explicit LsmFriction(const LsmParams& p) : params_(p) {}
    FrictionMethod method() const override { return FrictionMethod::lsm; }
    std::int64_t pattern_analyses() const override { return blocks_.analyses(); }
    std::int64_t factors_kept() const override { return blocks_.kept_total(); }
    const FrictionPhaseSeconds* phase_seconds() const override { return &phases_; }

    void solve(const Model&, const std::vector<Contact>& contacts, const HalfStep& hs,
               FrictionPairs& memory, FrictionCounters& cnt, FrictionOutput& out) override {
        const std::size_t n = contacts.size();
        const auto solve_start = std::chrono::steady_clock::now();
        timed(phases_.graph, [&] { update_graph(contacts, hs); });
        timed(phases_.setup, [&] {
            pair_slips(contacts, hs, w0_, wfree_);
            // G changed: refactor every component, unless the factored matrix did not
            blocks_.begin_solve(g_, graph_same_ ? nullptr : &remap_, factor_same_);
            warm_start(contacts, memory, out);
        });

        // Table III: the Newton solve of the QP, then the bouncing pairs, until they settle.
        left_bouncing_.assign(n, 0);
        bool ok = false;
        bool newton_converged = false;
        for (int outer = 1; outer <= params_.max_state_iterations; ++outer) {
            ++cnt.state_iterations;
            // After a converged Newton solve the sets and end slips hold for every pair the
            // bouncing pass did not touch: the next Newton solve starts from what it changed.
            // (warm_start() has set every bound pair's value: the first call need not)
            ok = active_set_newton(out.f, cnt, newton_converged, /*at_bounds=*/outer == 1);
            newton_converged = ok;
            if (!ok) {
                ok = primal_active_set(out.f, cnt);
                if (ok) ++cnt.primal_rescues;
            }
            if (!ok) ok = projected_gauss_seidel(out.f, cnt);
            if (!newton_converged) all_end_slips(out.f);  // else w_ is up to date
            if (!ok) break;
            if (!timed(phases_.bouncing, [&] { return bouncing_pass(hs.h, out); })) break;
            if (outer == params_.max_state_iterations) ok = false;
        }
        if (!ok) {
            // The paper's fallback: friction opposes slip and never exceeds the dynamic value.
            ++cnt.unconverged;
            for (std::size_t p = 0; p < n; ++p) {
                out.f[p] = clip(out.f[p], ad_[p]);
                if (out.f[p] * w_[p] > 0.0) out.f[p] = 0.0;
            }
            all_end_slips(out.f);
        }
        timed(phases_.states, [&] { record_states(memory, cnt, out); });
        if (factor_same_)
            phases_.same_matrix +=
                std::chrono::duration<double>(std::chrono::steady_clock::now() - solve_start)
                    .count();
    }

  private:
    // Warm start (Table III): last step's states and accelerations give the first guess of the
    // active set; pairs new to contact start dynamic, opposing their free slip. Also each
    // pair's dynamic bound a_d, G_pp, and the shift.
    void warm_start(const std::vector<Contact>& contacts, const FrictionPairs& memory,
                    FrictionOutput& out) {
        const std::size_t n = contacts.size();
        ad_.resize(n);
        gpp_.resize(n);
        kind_.resize(n);
        out.f.resize(n);  // (every value set below)
        out.tau_reverse.assign(n, std::numeric_limits<double>::quiet_NaN());
        // Each pair on its own (on the threads for large systems: the same values), through
        // raw pointers and selects, not branches (the states are too mixed to predict).
        const Contact* con = contacts.data();
        const std::uint8_t* state = memory.state.data();
        const double* accel = memory.accel.data();
        const double* wfree = wfree_.data();
        const double* c = g_.c.data();
        const int* pi = g_.pi.data();
        const int* pj = g_.pj.data();
        const double h = g_.h;
        double* ad = ad_.data();
        double* gpp = gpp_.data();
        Kind* kind = kind_.data();
        double* f = out.f.data();
        constexpr auto kStatic = static_cast<std::uint8_t>(PairState::static_);
        constexpr auto kStopping = static_cast<std::uint8_t>(PairState::stopping);
        parallel_for_if(static_cast<std::int64_t>(n), parallel_min_pairs(), [=](std::int64_t p) {
            const double a = con[p].a_dyn;
            const double g = h * (c[pi[p]] + c[pj[p]]);  // PairGraph::diagonal
            ad[p] = a;
            gpp[p] = g;
            const std::uint8_t st = state[p];
            const double fm = accel[p];
            const double wf = wfree[p];
            // Held if both ends are immovable to friction (nothing to solve); free if it was
            // static or stopping; else bound on the side of its last f (or against its free
            // slip).
            const int held = !(g > 0.0);
            const int was_static = (st == kStatic) | (st == kStopping);
            // the side: sign_of(fm), or -sign_of(wf) where fm is 0
            const int up = (fm > 0.0) | ((fm == 0.0) & (wf < 0.0));
            const int down = (fm < 0.0) | ((fm == 0.0) & (wf > 0.0));
            const int bound = up * kUpper + down * kLower;
            const int k = held * kHeld + (1 - held) * (1 - was_static) * bound;
            kind[p] = static_cast<Kind>(k);
            f[p] = k == kUpper ? a : (k == kLower ? -a : 0.0);
        });
        // The shift, 1e-12 of the factored matrix's largest diagonal entry: G's, or K's (2 if
        // some pair has both ends movable, else 1; PairGraph::unit_factor), which is the same
        // relative to G and depends on the pairs alone.
        double dmax = 0.0;
        if (g_.unit_factor) {
            for (std::size_t p = 0; p < n && dmax < 2.0; ++p)
                dmax = std::max(dmax, g_.factor_diagonal(static_cast<int>(p)));
        } else {
            dmax = max_of(static_cast<std::int32_t>(n), gpp_.data());  // exact: any order
        }
        shift_ = 1e-12 * dmax;
    }

    // Bouncing pairs (Eqs. 39-48, 66): on the dynamic bound with the slip reversed during the
    // half step of length h, they are held at s0 a_d (1 - 2 tau'/h). Records what changed in
    // changed_ (set) and moved_ (f); returns true if the Newton solve must run again.
    bool bouncing_pass(double h, FrictionOutput& out) {
        const double wtol = params_.slip_tolerance;
        const std::size_t n = out.f.size();
        changed_.clear();
        moved_.clear();
        // First, branch-free (a SIMD loop; on the threads for large systems), the pairs the
        // pass may change: those bouncing already and those on the bound whose slip reversed
        // (few); then each of them in ascending pair order, which makes the lists as one loop
        // over the pairs would make them.
        outcome_.resize(n);
        {
            const double* gpp = gpp_.data();
            const double* f = out.f.data();
            const double* ad = ad_.data();
            const double* w0 = w0_.data();
            const double* w = w_.data();
            const Kind* kind = kind_.data();
            const std::uint8_t* left = left_bouncing_.data();
            std::uint8_t* examine = outcome_.data();
            parallel_for_if(
                static_cast<std::int64_t>(n), parallel_min_pairs(), [=](std::int64_t p) {
                    const int was_bouncing = kind[p] == kHeld;
                    const int on_bound = was_bouncing | (std::abs(f[p]) >= ad[p]);
                    const int reversed =
                        (std::abs(w0[p]) > wtol) & !left[p] & (was_bouncing | (w0[p] * w[p] < 0.0));
                    examine[p] = static_cast<std::uint8_t>((gpp[p] > 0.0) &
                                                           (was_bouncing | (on_bound & reversed)));
                });
        }
        bool changed = false;
        for (std::size_t p = 0; p < n; ++p) {
            if (!outcome_[p]) continue;
            const bool was_bouncing = kind_[p] == kHeld;
            double fb = std::numeric_limits<double>::quiet_NaN();
            // A bouncing pair is re-examined by its reversal instant alone; a pair that left
            // the bouncing set may not re-enter it in this solve (no set cycling).
            if ((std::abs(w0_[p]) > wtol) && !left_bouncing_[p] &&
                (was_bouncing || w0_[p] * w_[p] < 0.0)) {
                const double s0 = sign_of(w0_[p]);
                const double k = gpp_[p] / h;  // slip acceleration per unit f
                const double a_ext = (w_[p] - w0_[p]) / h - k * out.f[p];
                const double slope = a_ext - s0 * k * ad_[p];  // before the reversal
                if (slope * s0 < 0.0) {
                    const double tau = -w0_[p] / slope;
                    if (tau < h) {
                        fb = s0 * ad_[p] * (1.0 - 2.0 * tau / h);
                        out.tau_reverse[p] = tau;
                    }
                }
            }
            const int pair = static_cast<int>(p);
            if (std::isfinite(fb)) {
                // Settled when the change would move the end slip by less than the slip
                // tolerance: the same accuracy the static pairs are held to.
                if (!was_bouncing || std::abs(fb - out.f[p]) * gpp_[p] > wtol) changed = true;
                if (!was_bouncing) changed_.push_back(pair);
                if (!same_bits(fb, out.f[p])) moved_.push_back(pair);
                kind_[p] = kHeld;
                out.f[p] = fb;
            } else if (was_bouncing) {
                left_bouncing_[p] = 1;
                kind_[p] = std::abs(out.f[p]) < ad_[p] ? kFree : (out.f[p] > 0 ? kUpper : kLower);
                out.tau_reverse[p] = std::numeric_limits<double>::quiet_NaN();
                changed = true;
                changed_.push_back(pair);
            }
        }
        return changed;
    }

    // States (Eq. 64), the friction memory for the next solve, and the diagnostics.
    void record_states(FrictionPairs& memory, FrictionCounters& cnt, const FrictionOutput& out) {
        const double wtol = params_.slip_tolerance;
        const auto n = static_cast<std::int64_t>(out.f.size());
        // Raw pointers (nothing reloaded through the vectors in the loop); every value computed
        // and then selected, so that the loop vectorises (a NaN or infinity of an unused side,
        // G_pp = 0's quotient, is discarded by its select).
        const double* w0 = w0_.data();
        const double* w = w_.data();
        const double* f = out.f.data();
        const double* tau = out.tau_reverse.data();
        const double* ad = ad_.data();
        const double* gpp = gpp_.data();
        const Kind* kind = kind_.data();
        std::uint8_t* state = memory.state.data();
        double* accel = memory.accel.data();
        static_assert(static_cast<int>(PairState::dynamic) == 0 &&
                      static_cast<int>(PairState::static_) == 1 &&
                      static_cast<int>(PairState::stopping) == 2 &&
                      static_cast<int>(PairState::starting) == 3 &&
                      static_cast<int>(PairState::bouncing) == 4);
        const auto one = [=](std::int64_t p) {
            const double a = ad[p], fp = f[p], wp = w[p];
            const int moving = std::abs(w0[p]) > 10.0 * wtol;
            // isfinite(tau) without the call: a NaN or infinity fails tau - tau == 0
            const int bouncing = (kind[p] == kHeld) & (tau[p] - tau[p] == 0.0);
            const int inside = std::abs(fp) < a;
            const int other = 1 - bouncing;
            // bouncing 4; inside: stopping 2 if moving, else static 1; on the bound: dynamic 0
            // if moving, else starting 3
            state[p] = static_cast<std::uint8_t>(
                4 * bouncing + other * (inside * (1 + moving) + (1 - inside) * 3 * (1 - moving)));
            accel[p] = fp;
            const int held_static = other & inside;  // static or stopping
            const int kkt_counts = (gpp[p] > 0.0) & other;
            const double y = fp - wp / gpp[p];
            const double y_hi = y < a ? y : a;  // clip(y, a) as selects
            const double y_clip = y_hi > -a ? y_hi : -a;
            // A residual that does not count is 0, which changes no maximum (both >= 0).
            return PairRecord{held_static, bouncing, other & (1 - inside),
                              held_static ? std::abs(wp) : 0.0,
                              kkt_counts ? std::abs(fp - y_clip) : 0.0};
        };
        // Counts are sums and residuals maxima: the same for any split over the threads.
        std::int64_t n_static = 0, n_bouncing = 0, n_sliding = 0;
        double slip_residual = cnt.max_slip_residual, kkt_residual = cnt.max_kkt_residual;
        if (n >= parallel_min_pairs()) {
#pragma omp parallel for simd schedule(static) reduction(+ : n_static, n_bouncing, n_sliding) \
    reduction(max : slip_residual, kkt_residual)
            for (std::int64_t p = 0; p < n; ++p) {
                const PairRecord r = one(p);
                n_static += r.held_static;
                n_bouncing += r.bouncing;
                n_sliding += r.sliding;
                slip_residual = slip_residual < r.slip ? r.slip : slip_residual;
                kkt_residual = kkt_residual < r.kkt ? r.kkt : kkt_residual;
            }
        } else {
            // (the loop of an OpenMP region, even one not forked, ran several times slower)
            auto local = one;
#pragma omp simd reduction(+ : n_static, n_bouncing, n_sliding) \
    reduction(max : slip_residual, kkt_residual)
            for (std::int64_t p = 0; p < n; ++p) {
                const PairRecord r = local(p);
                n_static += r.held_static;
                n_bouncing += r.bouncing;
                n_sliding += r.sliding;
                slip_residual = slip_residual < r.slip ? r.slip : slip_residual;
                kkt_residual = kkt_residual < r.kkt ? r.kkt : kkt_residual;
            }
        }
        cnt.static_pairs += n_static;
        cnt.bouncing_pairs += n_bouncing;
        cnt.sliding_pairs += n_sliding;
        cnt.max_slip_residual = slip_residual;
        cnt.max_kkt_residual = kkt_residual;
    }
    struct PairRecord {
        int held_static, bouncing, sliding;
        double slip, kkt;
    };

    // The pairs as a graph over their particles (rebuilt when the contact set changed), with
    // this half step's tangents and responses.
    void update_graph(const std::vector<Contact>& contacts, const HalfStep& hs) {
        const std::size_t n = contacts.size();
        bool same = graph_keys_.size() == n;
        for (std::size_t k = 0; same && k < n; ++k)
            same = graph_keys_[k] == pair_key(contacts[k].i, contacts[k].j);
        graph_same_ = same;
        if (!same) {
            // Old pair -> new pair (both lists sorted by key), for the carried components.
            remap_.assign(graph_keys_.size(), -1);
            std::size_t k = 0;
            for (std::size_t old = 0; old < graph_keys_.size(); ++old) {
                while (k < n && pair_key(contacts[k].i, contacts[k].j) < graph_keys_[old]) ++k;
                if (k < n && pair_key(contacts[k].i, contacts[k].j) == graph_keys_[old])
                    remap_[old] = static_cast<int>(k);
            }
            build_graph(contacts);
        }
        g_.h = hs.h;
        // The same pairs with the same tangents and the same movable particles: the second
        // half kick at one instant. Then K (PairGraph::unit_factor) is the last solve's.
        bool same_k = same && g_.unit_factor;
        for (std::size_t p = 0; same_k && p < n; ++p)
            same_k = same_bits(g_.tx[p], contacts[p].tx) && same_bits(g_.tz[p], contacts[p].tz);
        if (!same_k) {  // (else the tangents are these bits already)
            g_.tx.resize(n);
            g_.tz.resize(n);
            parallel_for_if(static_cast<std::int64_t>(n), parallel_min_pairs(),
                            [&](std::int64_t i) {
                                const auto p = static_cast<std::size_t>(i);
                                g_.tx[p] = contacts[p].tx;
                                g_.tz[p] = contacts[p].tz;
                            });
        }
        // One response d for every movable particle (a half kick's: the mask, or the mask
        // times the implicit half's damping): the factor is of K and G = h d K.
        // d: the first nonzero response; then one SIMD pass (a gather per particle) that stores
        // c and checks that every nonzero c is d, bit for bit, and that the movable particles
        // are the last solve's.
        const auto np = static_cast<std::int64_t>(g_.particles);
        g_.c.resize(static_cast<std::size_t>(np));
        double d = 0.0;
        for (std::int64_t k = 0; k < np && d == 0.0; ++k)
            d = hs.response[static_cast<std::size_t>(g_.glob[static_cast<std::size_t>(k)])];
        const auto d_bits = std::bit_cast<std::uint64_t>(d);
        const double* response = hs.response;
        const std::int32_t* glob = g_.glob.data();
        double* c = g_.c.data();
        int other = 0, moved = 0;
#pragma omp simd reduction(| : other, moved)
        for (std::int64_t k = 0; k < np; ++k) {
            const double ck = response[glob[k]];
            moved |= static_cast<int>((c[k] != 0.0) != (ck != 0.0));
            other |= static_cast<int>(ck != 0.0) &
                     static_cast<int>(std::bit_cast<std::uint64_t>(ck) != d_bits);
            c[k] = ck;
        }
        same_k = same_k && moved == 0;
        const bool uniform = other == 0;
        g_.unit_factor = uniform && d > 0.0;
        g_.factor_scale = g_.unit_factor ? hs.h * d : 1.0;
        factor_same_ = same_k && g_.unit_factor;
        dvx_.resize(g_.c.size());
        dvz_.resize(g_.c.size());
    }

    // Compact particle numbers in the order the pairs first name them, and each particle's
    // pairs (ascending) by counting.
    void build_graph(const std::vector<Contact>& contacts) {
        const std::size_t n = contacts.size();
        graph_keys_.resize(n);
        g_.pairs = static_cast<int>(n);
        g_.pi.resize(n);
        g_.pj.resize(n);
        g_.glob.clear();
        const auto number = [&](std::int32_t i) {
            const auto ui = static_cast<std::size_t>(i);
            if (ui >= compact_.size()) compact_.resize(ui + 1, -1);
            if (compact_[ui] < 0) {
                compact_[ui] = static_cast<int>(g_.glob.size());
                g_.glob.push_back(i);
            }
            return compact_[ui];
        };
        for (std::size_t p = 0; p < n; ++p) {
            graph_keys_[p] = pair_key(contacts[p].i, contacts[p].j);
            g_.pi[p] = number(contacts[p].i);
            g_.pj[p] = number(contacts[p].j);
        }
        for (const std::int32_t i : g_.glob) compact_[static_cast<std::size_t>(i)] = -1;
        g_.particles = static_cast<int>(g_.glob.size());
        const auto np = static_cast<std::size_t>(g_.particles);
        g_.first.assign(np + 1, 0);
        for (std::size_t p = 0; p < n; ++p) {
            ++g_.first[static_cast<std::size_t>(g_.pi[p]) + 1];
            ++g_.first[static_cast<std::size_t>(g_.pj[p]) + 1];
        }
        for (std::size_t k = 0; k < np; ++k) g_.first[k + 1] += g_.first[k];
        fill_.assign(g_.first.begin(), g_.first.end() - 1);
        g_.adj.resize(2 * n);
        g_.adj_sign.resize(2 * n);
        for (std::size_t p = 0; p < n; ++p) {
            for (const auto& [k, s] : {std::pair{g_.pi[p], 1.0}, std::pair{g_.pj[p], -1.0}}) {
                const auto q = static_cast<std::size_t>(fill_[static_cast<std::size_t>(k)]++);
                g_.adj[q] = static_cast<int>(p);
                g_.adj_sign[q] = s;
            }
        }
        part_mark_.assign(np, 0);
        part_tick_ = 0;
        row_mark_.assign(n, 0);
        row_tick_ = 0;
        seen_mark_.assign(n, 0);
        seen_tick_ = 0;
    }

    // dv_k = h c_k sum_p s_p,k f_p t_p over particle k's pairs, ascending: the particle's
    // velocity change from friction (friction.hpp). The same bits whichever pass computes it.
    void particle_change(std::size_t k, const std::vector<double>& f) {
        if (g_.c[k] == 0.0) {
            dvx_[k] = 0.0;
            dvz_[k] = 0.0;
            return;
        }
        double sx = 0.0, sz = 0.0;
        for (int q = g_.first[k]; q < g_.first[k + 1]; ++q) {
            const auto uq = static_cast<std::size_t>(q);
            const auto r = static_cast<std::size_t>(g_.adj[uq]);
            const double a = g_.adj_sign[uq] * f[r];
            sx += a * g_.tx[r];
            sz += a * g_.tz[r];
        }
        const double hc = g_.h * g_.c[k];
        dvx_[k] = hc * sx;
        dvz_[k] = hc * sz;
    }
    // w_p = w_free,p + (dv_i - dv_j) . t_p = (w_free + G f)_p.
    void end_slip(std::size_t p) {
        const auto i = static_cast<std::size_t>(g_.pi[p]);
        const auto j = static_cast<std::size_t>(g_.pj[p]);
        w_[p] = wfree_[p] + ((dvx_[i] - dvx_[j]) * g_.tx[p] + (dvz_[i] - dvz_[j]) * g_.tz[p]);
    }
    // Every end slip from f: by particles, then by pairs (each loop's items independent, so
    // on the threads for large systems with the same result).
    void all_end_slips(const std::vector<double>& f) {
        const auto np = static_cast<std::int64_t>(g_.particles);
        const auto n = static_cast<std::int64_t>(f.size());
        w_.resize(f.size());
        if (n >= parallel_min_pairs()) {
#pragma omp parallel for schedule(static)
            for (std::int64_t k = 0; k < np; ++k) particle_change(static_cast<std::size_t>(k), f);
#pragma omp parallel for schedule(static)
            for (std::int64_t p = 0; p < n; ++p) end_slip(static_cast<std::size_t>(p));
        } else {
            // On one thread the particles' sums are scattered from the pairs in ascending
            // order: each particle receives its pairs' terms in the order particle_change()
            // adds them (x + (-a) t is x - a t exactly), so the same bits without the
            // per-particle loops of one to four pairs.
            const int* pi = g_.pi.data();
            const int* pj = g_.pj.data();
            const double* tx = g_.tx.data();
            const double* tz = g_.tz.data();
            const double* fp = f.data();
            double* sx = dvx_.data();
            double* sz = dvz_.data();
            std::fill(sx, sx + np, 0.0);
            std::fill(sz, sz + np, 0.0);
            for (std::int64_t p = 0; p < n; ++p) {
                const double ax = fp[p] * tx[p];
                const double az = fp[p] * tz[p];
                sx[pi[p]] += ax;
                sz[pi[p]] += az;
                sx[pj[p]] -= ax;
                sz[pj[p]] -= az;
            }
            const double h = g_.h;
            const double* c = g_.c.data();
#pragma omp simd
            for (std::int64_t k = 0; k < np; ++k) {
                const double hc = h * c[k];
                sx[k] = c[k] != 0.0 ? hc * sx[k] : 0.0;
                sz[k] = c[k] != 0.0 ? hc * sz[k] : 0.0;
            }
            for (std::int64_t p = 0; p < n; ++p) end_slip(static_cast<std::size_t>(p));
        }
    }
    // After the pairs in `moved` changed f: the velocity changes of their particles and the
    // end slips of every pair at those particles, computed as all_end_slips() computes them
    // (the same bits). The pairs whose end slip was recomputed are appended to rows_.
    void end_slips_around(const std::vector<int>& moved, const std::vector<double>& f) {
        if (++part_tick_ == 0) {  // wrapped: no stale mark may equal the tick
            std::fill(part_mark_.begin(), part_mark_.end(), 0);
            part_tick_ = 1;
        }
        if (++row_tick_ == 0) {
            std::fill(row_mark_.begin(), row_mark_.end(), 0);
            row_tick_ = 1;
        }
        parts_.clear();
        for (const int p : moved)
            for (const int k :
                 {g_.pi[static_cast<std::size_t>(p)], g_.pj[static_cast<std::size_t>(p)]}) {
                const auto uk = static_cast<std::size_t>(k);
                if (g_.c[uk] == 0.0 || part_mark_[uk] == part_tick_) continue;  // dv stays 0
                part_mark_[uk] = part_tick_;
                parts_.push_back(k);
            }
        for (const int k : parts_) particle_change(static_cast<std::size_t>(k), f);
        for (const int k : parts_)
            for (int q = g_.first[static_cast<std::size_t>(k)];
                 q < g_.first[static_cast<std::size_t>(k) + 1]; ++q) {
                const auto r = static_cast<std::size_t>(g_.adj[static_cast<std::size_t>(q)]);
                if (row_mark_[r] == row_tick_) continue;
                row_mark_[r] = row_tick_;
                end_slip(r);
                see(static_cast<int>(r));
            }
    }
    // rows_: the pairs to classify after this Newton step, each once.
    void see(int p) {
        const auto up = static_cast<std::size_t>(p);
        if (seen_mark_[up] == seen_tick_) return;
        seen_mark_[up] = seen_tick_;
        rows_.push_back(p);
    }
    void start_rows() {
        if (++seen_tick_ == 0) {
            std::fill(seen_mark_.begin(), seen_mark_.end(), 0);
            seen_tick_ = 1;
        }
        rows_.clear();
    }

    // The Newton matrix brought to the current free set (only the components whose pairs
    // changed are factored anew). `changed`: the pairs whose set may have changed since the
    // last call (nullptr: any).
    bool factor_on_sets(FrictionCounters& cnt, const std::vector<int>* changed) {
        const bool ok = blocks_.factor(
            g_, [this](int p) { return kind_[static_cast<std::size_t>(p)] == kFree; },
            changed ? changed->data() : nullptr, changed ? changed->size() : 0, shift_, cnt);
        if (blocks_.factored_any()) ++cnt.factorizations;
        return ok;
    }
    // The Newton step on the blocks in solved_: G_CC df_C = -w_C (every other f held), in
    // newton_step_[p] for their pairs.
    void solve_blocks() {
        newton_step_.resize(kind_.size());
        blocks_.solve_all(solved_, newton_step_, [this](int b) {
            for (const int* m = blocks_.members_begin(b); m != blocks_.members_end(b); ++m)
                newton_step_[static_cast<std::size_t>(*m)] = -w_[static_cast<std::size_t>(*m)];
        });
    }
    // solved_: the blocks formed anew and those of the free pairs in `rows` (their end slip
    // changed), each once.
    void collect_blocks(const std::vector<int>& rows) {
        solved_ = blocks_.fresh();
        block_mark_.resize(blocks_.block_slots(), 0);
        if (++block_tick_ == 0) {
            std::fill(block_mark_.begin(), block_mark_.end(), 0);
            block_tick_ = 1;
        }
        for (const int b : solved_) block_mark_[static_cast<std::size_t>(b)] = block_tick_;
        for (const int r : rows) {
            if (kind_[static_cast<std::size_t>(r)] != kFree) continue;
            const auto b = static_cast<std::size_t>(blocks_.block_of(r));
            if (block_mark_[b] == block_tick_) continue;
            block_mark_[b] = block_tick_;
            solved_.push_back(static_cast<int>(b));
        }
    }

    void set_bound_values(std::vector<double>& f) const {
        const Kind* kind = kind_.data();
        const double* ad = ad_.data();
        double* fp = f.data();
        parallel_for_if(static_cast<std::int64_t>(f.size()), parallel_min_pairs(),
                        [=](std::int64_t p) {
                            const Kind k = kind[p];
                            fp[p] = k == kUpper ? ad[p] : (k == kLower ? -ad[p] : fp[p]);
                        });
    }

    // Every free pair ends within the slip tolerance (a branch-free SIMD reduction: it runs
    // over every pair at the end of each Newton solve).
    bool free_pairs_static() const {
        const Kind* kind = kind_.data();
        const double* w = w_.data();
        const double tol = params_.slip_tolerance;
        const auto n = static_cast<std::int64_t>(kind_.size());
        int moving = 0;
#pragma omp simd reduction(| : moving)
        for (std::int64_t p = 0; p < n; ++p)
            moving |= static_cast<int>(kind[p] == kFree) & static_cast<int>(std::abs(w[p]) > tol);
        return moving == 0;
    }

    // Newton on the free set with the sets updated from y = f - w_end/G_pp (primal-dual
    // active set, superlinear when it works); converged when the sets repeat and free pairs
    // end with |w| <= tolerance. It can cycle on non-M-matrix G: capped, then the monotone
    // method below takes over.
    // `resume`: the sets and end slips are those of the last (converged) call for every pair
    // but those in changed_ (set changed) and moved_ (f changed): the first step starts from
    // them as later steps do.
    // After the first step only what changed is redone: the pairs that changed set, the
    // components they touch or whose end slips moved, and the end slips next to a pair whose f
    // changed.
    // `at_bounds`: every bound pair's f is already its bound value.
    bool active_set_newton(std::vector<double>& f, FrictionCounters& cnt, bool resume,
                           bool at_bounds) {
        const std::size_t n = f.size();
        int it = 0;
        bool converged = false;
        if (!resume) moved_.clear();
        while (it < params_.max_newton_iterations) {
            ++it;
            start_rows();
            const bool first = it == 1 && !resume;
            const PhaseTimer timer(first ? phases_.first_newton : phases_.later_newton);
            if (first) {
                if (!at_bounds) set_bound_values(f);
                all_end_slips(f);
                if (!factor_on_sets(cnt, nullptr)) break;
                solved_.clear();
                blocks_.for_each_block([this](int b) { solved_.push_back(b); });
                solve_blocks();
                {
                    const Kind* kind = kind_.data();
                    const double* step = newton_step_.data();
                    double* fp = f.data();
                    parallel_for_if(static_cast<std::int64_t>(n), parallel_min_pairs(),
                                    [=](std::int64_t p) {
                                        fp[p] = kind[p] == kFree ? fp[p] + step[p] : fp[p];
                                    });
                }
                all_end_slips(f);
                classify</*AllPairs=*/true>(f);
            } else {
                // The pairs that changed set take their bound value; the end slips around them
                // follow; the blocks that changed or whose end slips moved take a Newton step.
                if (it > 1) moved_.clear();
                for (const int p : changed_) {
                    const auto up = static_cast<std::size_t>(p);
                    see(p);
                    if (kind_[up] == kFree || kind_[up] == kHeld) continue;  // fixed: f is set
                    const double v = kind_[up] == kUpper ? ad_[up] : -ad_[up];
                    if (same_bits(v, f[up])) continue;
                    f[up] = v;
                    moved_.push_back(p);
                }
                end_slips_around(moved_, f);
                if (!timed(phases_.later_factor, [&] { return factor_on_sets(cnt, &changed_); }))
                    break;
                collect_blocks(rows_);
                solve_blocks();
                moved_.clear();
                for (const int b : solved_)
                    for (const int* m = blocks_.members_begin(b); m != blocks_.members_end(b);
                         ++m) {
                        const int p = *m;
                        const auto up = static_cast<std::size_t>(p);
                        const double v = f[up] + newton_step_[up];
                        if (same_bits(v, f[up])) continue;
                        f[up] = v;
                        moved_.push_back(p);
                    }
                end_slips_around(moved_, f);
                classify</*AllPairs=*/false>(f);
            }
            if (changed_.empty()) {
                converged = free_pairs_static();
                break;
            }
        }
        cnt.newton_iterations += it;
        cnt.newton_max = std::max<std::int64_t>(cnt.newton_max, it);
        return converged;
    }

    // A pair's set from y = f - w_end/G_pp: kUpper if y > a_d, kLower if y < -a_d, else kFree;
    // a held pair keeps its kind (its quotient, perhaps 0/0, is not used). Integer selects,
    // no branches (the callers' loops vectorise on one thread).
    static int classified(int old, double y, double a_d) {
        const int k = static_cast<int>(y > a_d) * kUpper + static_cast<int>(y < -a_d) * kLower;
        const int held = old == kHeld;
        return held * old + (1 - held) * k;
    }
    // The sets from y = f - w_end/G_pp for the pairs in rows_, or for every pair in pair order
    // (AllPairs: the first Newton step's, a SIMD loop over the pairs themselves), each on its
    // own (on the threads for many), and changed_: those whose set changed, in that order.
    template <bool AllPairs>
    void classify(const std::vector<double>& f) {
        changed_.clear();
        const std::size_t count = AllPairs ? f.size() : rows_.size();
        outcome_.resize(count);
        const int* rows = rows_.data();
        Kind* kind = kind_.data();
        const double* fp = f.data();
        const double* w = w_.data();
        const double* gpp = gpp_.data();
        const double* ad = ad_.data();
        std::uint8_t* outcome = outcome_.data();
        parallel_for_if(static_cast<std::int64_t>(count), parallel_min_pairs(),
                        [=](std::int64_t i) {
                            const std::int64_t p = AllPairs ? i : rows[i];
                            const int old = kind[p];
                            const int now = classified(old, fp[p] - w[p] / gpp[p], ad[p]);
                            kind[p] = static_cast<Kind>(now);
                            outcome[i] = static_cast<std::uint8_t>(now != old);
                        });
        for (std::size_t i = 0; i < count; ++i)
            if (outcome_[i]) changed_.push_back(AllPairs ? static_cast<int>(i) : rows_[i]);
    }

    // The full Newton step on the current sets from f: target f + df for every free pair (in
    // newton_step_), every block solved.
    bool newton_targets(const std::vector<double>& f, FrictionCounters& cnt) {
        all_end_slips(f);
        if (!factor_on_sets(cnt, nullptr)) return false;
        solved_.clear();
        blocks_.for_each_block([this](int b) { solved_.push_back(b); });
        solve_blocks();
        for (std::size_t p = 0; p < f.size(); ++p)
            if (kind_[p] == kFree) newton_step_[p] += f[p];
        return true;
    }

    // Primal active-set method (monotone in the QP objective, finite): from a feasible f, step
    // toward the Newton solution of the current working set, stop at the first bound hit and
    // add it; at a full step release the bound pair whose end slip has the wrong sign.
    bool primal_active_set(std::vector<double>& f, FrictionCounters& cnt) {
        const std::size_t n = f.size();
        for (std::size_t p = 0; p < n; ++p) {
            if (kind_[p] == kHeld) continue;
            f[p] = clip(f[p], ad_[p]);
            kind_[p] = f[p] >= ad_[p] ? kUpper : (f[p] <= -ad_[p] ? kLower : kFree);
        }
        const int max_it = 4 * static_cast<int>(n) + 20;
        for (int it = 1; it <= max_it; ++it) {
            ++cnt.newton_iterations;
            if (!newton_targets(f, cnt)) return false;
            double alpha = 1.0;
            std::size_t block = n;
            for (std::size_t p = 0; p < n; ++p) {
                if (kind_[p] != kFree) continue;
                const double d = newton_step_[p] - f[p];
                double a = 1.0;
                if (d > 0.0 && f[p] + d > ad_[p]) a = (ad_[p] - f[p]) / d;
                if (d < 0.0 && f[p] + d < -ad_[p]) a = (-ad_[p] - f[p]) / d;
                if (a < alpha) {
                    alpha = a;
                    block = p;
                }
            }
            for (std::size_t p = 0; p < n; ++p)
                if (kind_[p] == kFree) f[p] += alpha * (newton_step_[p] - f[p]);
            if (block < n) {
                kind_[block] = f[block] > 0.0 ? kUpper : kLower;  // it reached +-a_d
                set_bound_values(f);
                continue;
            }
            all_end_slips(f);
            double worst = params_.slip_tolerance;
            std::size_t release = n;
            for (std::size_t p = 0; p < n; ++p) {
                const double v = kind_[p] == kUpper ? w_[p] : (kind_[p] == kLower ? -w_[p] : 0.0);
                if (v > worst) {
                    worst = v;
                    release = p;
                }
            }
            if (release == n) return free_pairs_static();
            kind_[release] = kFree;
        }
        return false;
    }

    // Projected Gauss-Seidel on the QP from the current f: each pair in turn takes the value
    // that zeroes its end slip, clipped to the dynamic bound. Monotone in the QP objective.
    bool projected_gauss_seidel(std::vector<double>& f, FrictionCounters& cnt) {
        const std::size_t n = f.size();
        for (std::size_t p = 0; p < n; ++p)
            if (kind_[p] != kHeld) f[p] = clip(f[p], ad_[p]);
        all_end_slips(f);
        for (int sweep = 1; sweep <= 5000; ++sweep) {
            for (std::size_t p = 0; p < n; ++p) {
                if (kind_[p] == kHeld) continue;
                const double fn = clip(f[p] - w_[p] / gpp_[p], ad_[p]);
                const double df = fn - f[p];
                if (df == 0.0) continue;
                f[p] = fn;
                w_[p] += gpp_[p] * df;
                g_.for_each_coupled(static_cast<int>(p), [&](int r, double v) {
                    w_[static_cast<std::size_t>(r)] += v * df;
                });
            }
            if (sweep % 10) continue;
            all_end_slips(f);  // drop accumulated update round-off
            bool done = true;
            for (std::size_t p = 0; p < n && done; ++p) {
                if (kind_[p] == kHeld) continue;
                if (std::abs(f[p]) < ad_[p])
                    done = std::abs(w_[p]) <= params_.slip_tolerance;
                else
                    done = f[p] * w_[p] <= 0.0;
            }
            if (done) {
                ++cnt.pgs_rescues;
                for (std::size_t p = 0; p < n; ++p)
                    if (kind_[p] != kHeld)
                        kind_[p] = std::abs(f[p]) < ad_[p] ? kFree : (f[p] > 0 ? kUpper : kLower);
                return true;
            }
        }
        return false;
    }

    LsmParams params_;
    FrictionPhaseSeconds phases_;  // this process's solves' time by phase
    PairGraph g_;
    std::vector<std::uint64_t> graph_keys_;  // contact keys the graph was built for
    bool graph_same_ = false;                // update_graph(): the pairs of the last solve
    bool factor_same_ = false;               // ... and the matrix the last solve factored
    std::vector<int> remap_;                 // ... else: old pair -> new pair (-1: gone)
    std::vector<int> compact_, fill_;        // build_graph() scratch
    std::vector<double> dvx_, dvz_;          // per particle: velocity change from friction
    BlockSpd blocks_;           // the Newton matrix, factored by components of the free pairs
    std::vector<int> solved_;   // the blocks the last Newton step solved
    std::vector<int> changed_;  // active_set_newton(): pairs that changed set in the last step
    std::vector<int> moved_;    // ... pairs whose f changed
    std::vector<int> rows_;     // ... pairs to classify (end slip recomputed or set changed)
    std::vector<int> parts_;    // end_slips_around(): particles whose dv was recomputed
    std::vector<std::uint32_t> block_mark_, row_mark_, part_mark_, seen_mark_;
    std::uint32_t block_tick_ = 0, row_tick_ = 0, part_tick_ = 0, seen_tick_ = 0;
    double shift_ = 0.0;
    std::vector<double> w0_, wfree_, w_, ad_, gpp_;
    std::vector<double> newton_step_;  // a Newton step on the solved blocks' pairs
    std::vector<Kind> kind_;
    std::vector<std::uint8_t> left_bouncing_;
    std::vector<std::uint8_t> outcome_;  // per pair or row: what a pass found (its lists follow)
};

}  // namespace

std::unique_ptr<FrictionSolver> make_lsm_solver(const Model& m) {
    return std::make_unique<LsmFriction>(m.params.friction.lsm);
}

}  // namespace lsm
