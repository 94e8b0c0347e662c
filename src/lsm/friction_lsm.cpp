// `lsm` friction (Eqs. 39-66, Tables II-IV) solved as what one half step is (SPEC §3): with
// bouncing pairs set aside, the box-constrained convex QP
//     min 1/2 f'Gf + w_free'f   subject to |f_p| <= a_d,p,
// whose optimality conditions are the implicit Coulomb law at the end of the half step:
//   |f_p| < a_d  =>  w_end,p = 0          (static / stopping pairs, Eq. 41)
//   f_p = -a_d   =>  w_end,p >= 0,  f_p = +a_d => w_end,p <= 0   (dynamic / starting)
// with w_end = w_free + G f. The paper's Newton iteration on q(a_s) = 0 (Eq. 49) for a fixed
// state set, inside the state-update loop (Table III), is a primal-dual active-set method on
// this QP; we run that method (Newton on the free set, sets updated from y = f - w/G_pp) with
// the SPD system factored by the connected components of the free pairs (BlockSpd: dense
// Cholesky for small ones, CHOLMOD's LDL' for large ones; LU with pivoting, KLU, only if D is
// not safely positive); after a solve's first Newton step only what changed is redone.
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
#include <cmath>
#include <limits>
#include <stdexcept>

#include "lsm/friction.hpp"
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

class LsmFriction final : public FrictionSolver {
  public:
    explicit LsmFriction(const LsmParams& p) : params_(p) {}
    FrictionMethod method() const override { return FrictionMethod::lsm; }
    std::int64_t pattern_analyses() const override { return blocks_.analyses(); }

    void solve(const Model&, const std::vector<Contact>& contacts, const HalfStep& hs,
               FrictionPairs& memory, FrictionCounters& cnt, FrictionOutput& out) override {
        const std::size_t n = contacts.size();
        update_coupling_pattern(contacts, g_);
        compute_coupling_values(contacts, hs, g_);
        pair_slips(contacts, hs, w0_, wfree_);
        blocks_.begin_solve(g_.n);  // G changed: no factor of this solve is kept
        ad_.resize(n);
        gpp_.resize(n);
        double gmax = 0.0;
        for (std::size_t p = 0; p < n; ++p) {
            ad_[p] = contacts[p].a_dyn;
            gpp_[p] = g_.value[static_cast<std::size_t>(g_.diag[p])];
            gmax = std::max(gmax, gpp_[p]);
        }
        shift_ = 1e-12 * gmax;
        const double wtol = params_.slip_tolerance;

        // Warm start (Table III): last step's states and accelerations give the first guess
        // of the active set; pairs new to contact start dynamic, opposing their free slip.
        kind_.resize(n);
        out.f.assign(n, 0.0);
        out.tau_reverse.assign(n, std::numeric_limits<double>::quiet_NaN());
        for (std::size_t p = 0; p < n; ++p) {
            const auto st = static_cast<PairState>(memory.state[p]);
            const double fm = memory.accel[p];
            if (gpp_[p] <= 0.0) {
                kind_[p] = kHeld;  // both ends immovable to friction: nothing to solve
            } else if (st == PairState::static_ || st == PairState::stopping) {
                kind_[p] = kFree;
            } else {
                const double s = fm != 0.0 ? sign_of(fm) : -sign_of(wfree_[p]);
                kind_[p] = s > 0 ? kUpper : (s < 0 ? kLower : kFree);
            }
            out.f[p] = kind_[p] == kUpper ? ad_[p] : (kind_[p] == kLower ? -ad_[p] : 0.0);
        }

        left_bouncing_.assign(n, 0);
        bool ok = false;
        bool newton_converged = false;
        for (int outer = 1; outer <= params_.max_state_iterations; ++outer) {
            ++cnt.state_iterations;
            // After a converged Newton solve the sets and end slips hold for every pair the
            // loop below did not touch: the next Newton solve starts from what it changed.
            ok = active_set_newton(out.f, cnt, newton_converged);
            newton_converged = ok;
            if (!ok) {
                ok = primal_active_set(out.f, cnt);
                if (ok) ++cnt.primal_rescues;
            }
            if (!ok) ok = projected_gauss_seidel(out.f, cnt);
            if (!newton_converged) end_slips(g_, wfree_, out.f, w_);  // else w_ is up to date
            if (!ok) break;
            changed_.clear();
            moved_.clear();
            // Bouncing pairs: on the dynamic bound, slip reversed during the half step.
            bool changed = false;
            for (std::size_t p = 0; p < n; ++p) {
                if (gpp_[p] <= 0.0) continue;
                const bool was_bouncing = kind_[p] == kHeld;
                const bool on_bound = was_bouncing || std::abs(out.f[p]) >= ad_[p];
                double fb = std::numeric_limits<double>::quiet_NaN();
                // A bouncing pair is re-examined by its reversal instant alone; a pair that
                // left the bouncing set may not re-enter it in this solve (no set cycling).
                if (on_bound && std::abs(w0_[p]) > wtol && !left_bouncing_[p] &&
                    (was_bouncing || w0_[p] * w_[p] < 0.0)) {
                    const double s0 = sign_of(w0_[p]);
                    const double k = gpp_[p] / hs.h;  // slip acceleration per unit f
                    const double a_ext = (w_[p] - w0_[p]) / hs.h - k * out.f[p];
                    const double slope = a_ext - s0 * k * ad_[p];  // before the reversal
                    if (slope * s0 < 0.0) {
                        const double tau = -w0_[p] / slope;
                        if (tau < hs.h) {
                            fb = s0 * ad_[p] * (1.0 - 2.0 * tau / hs.h);
                            out.tau_reverse[p] = tau;
                        }
                    }
                }
                if (std::isfinite(fb)) {
                    // Settled when the change would move the end slip by less than the slip
                    // tolerance: the same accuracy the static pairs are held to.
                    if (!was_bouncing || std::abs(fb - out.f[p]) * gpp_[p] > wtol) changed = true;
                    if (!was_bouncing) changed_.push_back(static_cast<int>(p));
                    if (!same_bits(fb, out.f[p])) moved_.push_back(static_cast<int>(p));
                    kind_[p] = kHeld;
                    out.f[p] = fb;
                } else if (was_bouncing) {
                    left_bouncing_[p] = 1;
                    kind_[p] =
                        std::abs(out.f[p]) < ad_[p] ? kFree : (out.f[p] > 0 ? kUpper : kLower);
                    out.tau_reverse[p] = std::numeric_limits<double>::quiet_NaN();
                    changed = true;
                    changed_.push_back(static_cast<int>(p));
                }
            }
            if (!changed) break;
            if (outer == params_.max_state_iterations) ok = false;
        }
        if (!ok) {
            // The paper's fallback: friction opposes slip and never exceeds the dynamic value.
            ++cnt.unconverged;
            for (std::size_t p = 0; p < n; ++p) {
                out.f[p] = clip(out.f[p], ad_[p]);
                if (out.f[p] * w_[p] > 0.0) out.f[p] = 0.0;
            }
            end_slips(g_, wfree_, out.f, w_);
        }

        // States (Eq. 64) and diagnostics.
        for (std::size_t p = 0; p < n; ++p) {
            const bool moving = std::abs(w0_[p]) > 10.0 * wtol;
            PairState st;
            if (kind_[p] == kHeld && std::isfinite(out.tau_reverse[p]))
                st = PairState::bouncing;
            else if (std::abs(out.f[p]) < ad_[p])
                st = moving ? PairState::stopping : PairState::static_;
            else
                st = moving ? PairState::dynamic : PairState::starting;
            memory.state[p] = static_cast<std::uint8_t>(st);
            memory.accel[p] = out.f[p];
            if (st == PairState::static_ || st == PairState::stopping) {
                ++cnt.static_pairs;
                cnt.max_slip_residual = std::max(cnt.max_slip_residual, std::abs(w_[p]));
            } else if (st == PairState::bouncing) {
                ++cnt.bouncing_pairs;
            } else {
                ++cnt.sliding_pairs;
            }
            if (gpp_[p] > 0.0 && st != PairState::bouncing) {
                const double y = out.f[p] - w_[p] / gpp_[p];
                cnt.max_kkt_residual =
                    std::max(cnt.max_kkt_residual, std::abs(out.f[p] - clip(y, ad_[p])));
            }
        }
    }

  private:
    // Newton solution on the current sets: free rows G_FF f_F = -(w_free_F + G_FB f_B) (the
    // paper's linear system, Eq. 55), other rows keep their value. The matrix depends only on
    // which pairs are free (G and the shift are fixed within a solve) and is block diagonal
    // over the components of the free pairs (BlockSpd): a Newton step refactors only the
    // components whose pairs changed. `moved` null: every component is solved (result in
    // newton_rhs_f_ for every free pair); otherwise only the new components and those next to a
    // bound pair in `moved` (the bound pairs whose value changed since the last call; the right
    // side of no other component changed). The solved blocks are listed in solved_.
    bool solve_on_sets(const std::vector<double>& f, FrictionCounters& cnt,
                       const std::vector<int>* moved) {
        const std::size_t n = f.size();
        newton_rhs_f_.resize(n);
        free_now_.resize(n);
        for (std::size_t p = 0; p < n; ++p) free_now_[p] = kind_[p] == kFree ? 1 : 0;
        const bool ok = blocks_.factor(g_.col_begin.data(), g_.row.data(), g_.value.data(),
                                       free_now_, shift_, cnt);
        if (!blocks_.fresh().empty()) ++cnt.factorizations;
        if (!ok) return false;
        solved_.clear();
        if (!moved) {
            blocks_.for_each_block([this](int b) { solved_.push_back(b); });
        } else {
            solved_ = blocks_.fresh();
            block_mark_.resize(blocks_.block_slots(), 0);
            if (++block_tick_ == 0) {
                std::fill(block_mark_.begin(), block_mark_.end(), 0);
                block_tick_ = 1;
            }
            for (const int b : solved_) block_mark_[static_cast<std::size_t>(b)] = block_tick_;
            for (const int c : *moved)
                for (int q = g_.col_begin[static_cast<std::size_t>(c)];
                     q < g_.col_begin[static_cast<std::size_t>(c) + 1]; ++q) {
                    const int r = g_.row[static_cast<std::size_t>(q)];
                    if (kind_[static_cast<std::size_t>(r)] != kFree) continue;
                    const auto b = static_cast<std::size_t>(blocks_.block_of(r));
                    if (block_mark_[b] == block_tick_) continue;
                    block_mark_[b] = block_tick_;
                    solved_.push_back(static_cast<int>(b));
                }
        }
        // Each block reads G and f and writes its own pairs' rows: blocks may run on separate
        // threads with the same result.
        const auto solve_block = [&](int b) {
            // Right side by rows, bound columns in ascending order (G is exactly symmetric).
            for (const int p : blocks_.members(b)) {
                const auto up = static_cast<std::size_t>(p);
                double v = -wfree_[up];
                for (int q = g_.col_begin[up]; q < g_.col_begin[up + 1]; ++q) {
                    const auto c = static_cast<std::size_t>(g_.row[static_cast<std::size_t>(q)]);
                    if (kind_[c] != kFree) v -= g_.value[static_cast<std::size_t>(q)] * f[c];
                }
                newton_rhs_f_[up] = v;
            }
            blocks_.solve(b, newton_rhs_f_);
        };
        const auto nsolved = static_cast<std::int64_t>(solved_.size());
        if (!moved && n >= BlockSpd::kParallelMinPairs) {
#pragma omp parallel for schedule(dynamic, 32)
            for (std::int64_t k = 0; k < nsolved; ++k)
                solve_block(solved_[static_cast<std::size_t>(k)]);
        } else {
            for (const int b : solved_) solve_block(b);
        }
        return true;
    }

    // w_r = w_free,r + sum_p G_rp f_p, p ascending, skipping f_p == 0: what end_slips()
    // computes for row r (G is exactly symmetric, so column r holds row r).
    void end_slip_row(std::size_t r, const std::vector<double>& f) {
        double v = wfree_[r];
        for (int q = g_.col_begin[r]; q < g_.col_begin[r + 1]; ++q) {
            const double fp = f[static_cast<std::size_t>(g_.row[static_cast<std::size_t>(q)])];
            if (fp == 0.0) continue;
            v += g_.value[static_cast<std::size_t>(q)] * fp;
        }
        w_[r] = v;
    }
    // end_slips() by rows: the same bits, and rows may run on separate threads.
    void all_end_slips(const std::vector<double>& f) {
        const auto n = static_cast<std::int64_t>(f.size());
        w_.resize(f.size());
        if (static_cast<std::size_t>(n) >= BlockSpd::kParallelMinPairs) {
#pragma omp parallel for schedule(static)
            for (std::int64_t r = 0; r < n; ++r) end_slip_row(static_cast<std::size_t>(r), f);
        } else {
            for (std::int64_t r = 0; r < n; ++r) end_slip_row(static_cast<std::size_t>(r), f);
        }
    }

    void set_bound_values(std::vector<double>& f) const {
        for (std::size_t p = 0; p < f.size(); ++p) {
            if (kind_[p] == kUpper) f[p] = ad_[p];
            if (kind_[p] == kLower) f[p] = -ad_[p];
        }
    }

    bool free_pairs_static() const {
        for (std::size_t p = 0; p < kind_.size(); ++p)
            if (kind_[p] == kFree && std::abs(w_[p]) > params_.slip_tolerance) return false;
        return true;
    }

    // Newton on the free set with the sets updated from y = f - w_end/G_pp (primal-dual
    // active set, superlinear when it works); converged when the sets repeat and free pairs
    // end with |w| <= tolerance. It can cycle on non-M-matrix G: capped, then the monotone
    // method below takes over.
    // `resume`: the sets and end slips are those of the last (converged) call for every pair
    // but those in changed_ (set changed) and moved_ (f changed): the first step starts from
    // them as later steps do.
    bool active_set_newton(std::vector<double>& f, FrictionCounters& cnt, bool resume) {
        const std::size_t n = f.size();
        int it = 0;
        bool converged = false;
        // After the first step only what changed is redone: the pairs that changed set, the
        // components they touch, and the end slips next to a pair whose f changed. Each value
        // is computed as the full step computes it (rows of a symmetric G in ascending order),
        // so the result is the same, bit for bit, as redoing everything.
        if (row_mark_.size() != n) {
            row_mark_.assign(n, 0);
            row_tick_ = 0;
        }
        if (!resume) moved_.clear();
        while (it < params_.max_newton_iterations) {
            ++it;
            if (it == 1 && !resume) {
                set_bound_values(f);
                if (!solve_on_sets(f, cnt, nullptr)) break;
                for (std::size_t p = 0; p < n; ++p)
                    if (kind_[p] == kFree) f[p] = newton_rhs_f_[p];
                all_end_slips(f);
                rows_.resize(n);
                for (std::size_t p = 0; p < n; ++p) rows_[p] = static_cast<int>(p);
            } else {
                if (it > 1) moved_.clear();
                for (const int p : changed_) {
                    const auto up = static_cast<std::size_t>(p);
                    if (kind_[up] == kFree || kind_[up] == kHeld) continue;  // fixed: f is set
                    const double v = kind_[up] == kUpper ? ad_[up] : -ad_[up];
                    if (same_bits(v, f[up])) continue;
                    f[up] = v;
                    moved_.push_back(p);
                }
                if (!solve_on_sets(f, cnt, &moved_)) break;
                for (const int b : solved_)
                    for (const int p : blocks_.members(b)) {
                        const auto up = static_cast<std::size_t>(p);
                        if (same_bits(newton_rhs_f_[up], f[up])) continue;
                        f[up] = newton_rhs_f_[up];
                        moved_.push_back(p);
                    }
                // End slips of the rows next to a pair whose f changed, as end_slips() does,
                // and of the pairs that changed set (their y is looked at again).
                if (++row_tick_ == 0) {  // wrapped: no stale mark may equal the tick
                    std::fill(row_mark_.begin(), row_mark_.end(), 0);
                    row_tick_ = 1;
                }
                rows_.clear();
                for (const int p : changed_) {
                    const auto up = static_cast<std::size_t>(p);
                    if (row_mark_[up] == row_tick_) continue;
                    row_mark_[up] = row_tick_;
                    rows_.push_back(p);
                }
                for (const int p : moved_)
                    for (int q = g_.col_begin[static_cast<std::size_t>(p)];
                         q < g_.col_begin[static_cast<std::size_t>(p) + 1]; ++q) {
                        const auto r =
                            static_cast<std::size_t>(g_.row[static_cast<std::size_t>(q)]);
                        if (row_mark_[r] == row_tick_) continue;
                        row_mark_[r] = row_tick_;
                        rows_.push_back(static_cast<int>(r));
                    }
                for (const int r : rows_) end_slip_row(static_cast<std::size_t>(r), f);
            }
            changed_.clear();
            for (const int r : rows_) {
                const auto p = static_cast<std::size_t>(r);
                if (kind_[p] == kHeld) continue;
                const double y = f[p] - w_[p] / gpp_[p];
                const Kind k = y > ad_[p] ? kUpper : (y < -ad_[p] ? kLower : kFree);
                if (k != kind_[p]) changed_.push_back(r);
                kind_[p] = k;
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
            if (!solve_on_sets(f, cnt, nullptr)) return false;
            double alpha = 1.0;
            std::size_t block = n;
            for (std::size_t p = 0; p < n; ++p) {
                if (kind_[p] != kFree) continue;
                const double d = newton_rhs_f_[p] - f[p];
                double a = 1.0;
                if (d > 0.0 && f[p] + d > ad_[p]) a = (ad_[p] - f[p]) / d;
                if (d < 0.0 && f[p] + d < -ad_[p]) a = (-ad_[p] - f[p]) / d;
                if (a < alpha) {
                    alpha = a;
                    block = p;
                }
            }
            for (std::size_t p = 0; p < n; ++p)
                if (kind_[p] == kFree) f[p] += alpha * (newton_rhs_f_[p] - f[p]);
            if (block < n) {
                kind_[block] = f[block] > 0.0 ? kUpper : kLower;  // it reached +-a_d
                set_bound_values(f);
                continue;
            }
            end_slips(g_, wfree_, f, w_);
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
        end_slips(g_, wfree_, f, w_);
        for (int sweep = 1; sweep <= 5000; ++sweep) {
            for (std::size_t p = 0; p < n; ++p) {
                if (kind_[p] == kHeld) continue;
                const double fn = clip(f[p] - w_[p] / gpp_[p], ad_[p]);
                const double df = fn - f[p];
                if (df == 0.0) continue;
                f[p] = fn;
                for (int q = g_.col_begin[p]; q < g_.col_begin[p + 1]; ++q)
                    w_[static_cast<std::size_t>(g_.row[static_cast<std::size_t>(q)])] +=
                        g_.value[static_cast<std::size_t>(q)] * df;
            }
            if (sweep % 10) continue;
            end_slips(g_, wfree_, f, w_);  // drop accumulated update round-off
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
    ContactCoupling g_;
    std::vector<std::uint8_t> free_now_;
    BlockSpd blocks_;           // the Newton matrix, factored by components of the free pairs
    std::vector<int> solved_;   // solve_on_sets(): the blocks it solved
    std::vector<int> changed_;  // active_set_newton(): pairs that changed set in the last step
    std::vector<int> moved_;    // ... pairs whose f changed
    std::vector<int> rows_;     // ... rows whose end slip was recomputed
    std::vector<std::uint32_t> block_mark_, row_mark_;
    std::uint32_t block_tick_ = 0, row_tick_ = 0;
    double shift_ = 0.0;
    std::vector<double> w0_, wfree_, w_, ad_, gpp_;
    std::vector<double> newton_rhs_f_;  // a Newton step's right side, solved in place: free f
    std::vector<Kind> kind_;
    std::vector<std::uint8_t> left_bouncing_;
};

}  // namespace

std::unique_ptr<FrictionSolver> make_lsm_solver(const Model& m) {
    return std::make_unique<LsmFriction>(m.params.friction.lsm);
}

}  // namespace lsm
