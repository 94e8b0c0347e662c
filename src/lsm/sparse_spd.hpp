// The factorizations of the lsm friction solve (friction_lsm.cpp): the pairs as a graph over
// their particles (PairGraph), its Newton system by the components of its free pairs (BlockSpd:
// dense Cholesky or a sparse LDL' per component), and KLU's pivoted LU as the fallback.
// Header-only so that the unit tests can check them directly (tests/unit/test_friction.cpp).
#pragma once

#include <amd.h>
#include <klu.h>
extern "C" {  // (ldl.h declares its functions without C linkage of its own)
#include <ldl.h>
}

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

#include "lsm/parallel.hpp"
#include "lsm/state.hpp"

namespace lsm {

// RAII wrapper of KLU's C API, the fallback of the Cholesky and LDL' factors: analyze, factor, then
// refactor with the same pivot order while that stays well conditioned (DEPS.md: 2-4x faster
// than re-factoring) within one solve.
class Klu {
  public:
    Klu() {
        klu_defaults(&common_);
        common_.halt_if_singular = 0;
    }
    ~Klu() { release(); }
    Klu(const Klu&) = delete;
    Klu& operator=(const Klu&) = delete;

    void analyze(int n, const std::vector<int>& ap, const std::vector<int>& ai) {
        release();
        n_ = n;
        ap_ = ap;
        ai_ = ai;
        sym_ = klu_analyze(n_, ap_.data(), ai_.data(), &common_);
        if (!sym_) throw std::runtime_error("KLU analysis failed");
    }
    // Returns false if the matrix is numerically singular.
    bool factor(std::vector<double>& ax, FrictionCounters& cnt) {
        if (num_) {
            if (klu_refactor(ap_.data(), ai_.data(), ax.data(), sym_, num_, &common_) &&
                klu_rcond(sym_, num_, &common_) && common_.rcond > 1e-13) {
                ++cnt.klu_factorizations;
                return true;
            }
            klu_free_numeric(&num_, &common_);
        }
        num_ = klu_factor(ap_.data(), ai_.data(), ax.data(), sym_, &common_);
        ++cnt.klu_factorizations;
        return num_ != nullptr && common_.status == KLU_OK;
    }
    void solve(std::vector<double>& b) { klu_solve(sym_, num_, n_, 1, b.data(), &common_); }
    // Each half-step solve starts with a fresh factorization: klu_refactor keeps the pivot
    // order of an earlier factorization, and if that came from a previous step the result
    // would depend on history outside the State (a resumed run would differ in the last bits).
    // Within one solve the pivots are reused.
    void begin_solve() {
        if (num_) klu_free_numeric(&num_, &common_);
    }

  private:
    void release() {
        if (num_) klu_free_numeric(&num_, &common_);
        if (sym_) klu_free_symbolic(&sym_, &common_);
    }
    klu_common common_{};
    klu_symbolic* sym_ = nullptr;
    klu_numeric* num_ = nullptr;
    int n_ = 0;
    std::vector<int> ap_, ai_;
};

// The simplicial LDL' of a large component of the lsm Newton system (above kDenseMax pairs):
// SuiteSparse's AMD ordering (amd_order) and its LDL package (ldl_symbolic, ldl_numeric: an
// up-looking factorization, Davis, ACM TOMS 31, 2005), called directly. CHOLMOD's analyse and
// factorize did the same work through permuted transposes and copies of the matrix on every
// call, which cost more than the ordering and the factorization themselves (a gouge's
// components change pattern almost every step: thousands of analyses a run). The component's
// matrix is symmetric positive definite (G_FF plus the shift), so it needs no pivoting and its
// factor depends only on its values and pattern: nothing carries over from one solve to the
// next that the State does not determine. A factor whose D is not safely positive (G is
// singular where contact loops make constraints redundant, and the shift is only 1e-12 of the
// largest diagonal) is reported so that the caller falls back to KLU with pivoting.
class SparseLdl {
  public:
    // a: both triangles, rows sorted, no duplicates (what amd_order reads; ldl reads the upper
    // one). Returns false if the factor is not usable: D not safely positive (min D <= 1e-13
    // max D).
    bool factor(int n, std::vector<int>& ap, std::vector<int>& ai, std::vector<double>& ax) {
        // The pattern of the last analysis (a component carried into the next half step with
        // the same pairs: the flat fault's chain through a stick phase): its ordering and
        // symbolic factor hold (AMD reads the pattern alone), and only the numeric
        // factorization is done again, into the same factor.
        const bool same_pattern = analysed_ && n == n_ && ap == pattern_ap_ && ai == pattern_ai_;
        const auto un = static_cast<std::size_t>(n);
        if (!same_pattern) {
            n_ = n;
            pattern_ap_ = ap;
            pattern_ai_ = ai;
            perm_.resize(un);
            pinv_.resize(un);
            lp_.resize(un + 1);
            parent_.resize(un);
            lnz_.resize(un);
            flag_.resize(un);
            if (amd_order(n, ap.data(), ai.data(), perm_.data(), nullptr, nullptr) != AMD_OK)
                throw std::runtime_error("AMD ordering failed");
            ldl_symbolic(n, ap.data(), ai.data(), lp_.data(), parent_.data(), lnz_.data(),
                         flag_.data(), perm_.data(), pinv_.data());
            const auto nnz = static_cast<std::size_t>(lp_[un]);
            li_.resize(nnz);
            lx_.resize(nnz);
            d_.resize(un);
            y_.resize(un);
            pattern_.resize(un);
            analysed_ = true;
            ++analyses_;
        }
        if (ldl_numeric(n, ap.data(), ai.data(), ax.data(), lp_.data(), parent_.data(), lnz_.data(),
                        li_.data(), lx_.data(), d_.data(), y_.data(), pattern_.data(), flag_.data(),
                        perm_.data(), pinv_.data()) != n)
            return false;  // a zero pivot
        double dmin = std::numeric_limits<double>::infinity(), dmax = 0.0;
        for (std::size_t j = 0; j < un; ++j) {
            dmin = std::min(dmin, d_[j]);
            dmax = std::max(dmax, d_[j]);
        }
        return dmin > 1e-13 * dmax;
    }
    // b <- A^-1 b.
    void solve(std::vector<double>& b) {
        const auto un = static_cast<std::size_t>(n_);
        y_.resize(un);
        ldl_perm(n_, y_.data(), b.data(), perm_.data());
        ldl_lsolve(n_, y_.data(), lp_.data(), li_.data(), lx_.data());
        ldl_dsolve(n_, y_.data(), d_.data());
        ldl_ltsolve(n_, y_.data(), lp_.data(), li_.data(), lx_.data());
        ldl_permt(n_, b.data(), y_.data(), perm_.data());
    }

    // Analyses (orderings and symbolic factors) so far.
    std::int64_t analyses() const { return analyses_; }

  private:
    int n_ = 0;
    bool analysed_ = false;
    std::vector<int> pattern_ap_, pattern_ai_;  // of the analysis held
    std::vector<int> perm_, pinv_, lp_, parent_, lnz_, flag_, li_, pattern_;
    std::vector<double> lx_, d_, y_;
    std::int64_t analyses_ = 0;
};

// The pairs of one lsm solve as a graph over their particles (friction.hpp: w_end = w_free +
// G f with G = h J C J'). Pairs couple only through a shared particle k:
//     G_rp = h c_k s_r,k s_p,k (t_r . t_p)  (r != p),      G_pp = h (c_i + c_j),
// with s = +1 for a pair's first particle and -1 for its second. So G f is never formed as a
// matrix: dv_k = h c_k sum_p s_p,k f_p t_p per particle, then w_p = w_free,p + (dv_i - dv_j) . t_p,
// two passes over the pairs instead of one over the ~6 entries per pair of G; the entries are
// computed where a factor needs them (free pairs only). Particles are numbered compactly in the
// order the pairs first name them.
struct PairGraph {
    int pairs = 0;
    int particles = 0;
    double h = 0.0;                  // half-step length
    std::vector<int> pi, pj;         // per pair: its first and second particle (compact)
    std::vector<double> tx, tz;      // per pair: the tangent t
    std::vector<int> first;          // per particle: its pairs start at adj[first[k]]
    std::vector<int> adj;            // the pairs of each particle, ascending
    std::vector<double> adj_sign;    // s_p,k of each entry of adj
    std::vector<double> c;           // per particle: response c (0: immovable to friction)
    std::vector<std::int32_t> glob;  // per particle: its index in the model
    // What BlockSpd factors. A half kick gives every movable particle one response d (c is 0
    // or d: the free-particle mask, times the implicit half's damping), so G = h d K with
    //     K_rp = s_r,k s_p,k (t_r . t_p)  (k shared, c_k != 0),   K_pp = [c_i != 0] + [c_j != 0],
    // which depends on the pairs and their tangents alone. With unit_factor the factor is of K
    // (plus its own shift) and a solve divides by factor_scale = h d: the two half kicks at
    // one instant (the implicit one ending a step and the explicit one starting the next: the
    // same contacts) then have the same factor, which the second keeps. Without it (responses
    // that differ between particles) the factor is of G itself and factor_scale is 1.
    bool unit_factor = false;
    double factor_scale = 1.0;

    double diagonal(int p) const {
        const auto up = static_cast<std::size_t>(p);
        return h * (c[static_cast<std::size_t>(pi[up])] + c[static_cast<std::size_t>(pj[up])]);
    }
    // fn(r, G_rp) for every pair r != p that shares a particle of p with c != 0: first those
    // of p's first particle, then those of its second, each ascending.
    template <class F>
    void for_each_coupled(int p, F&& fn) const {
        for_each_coupled_if(
            p, [](int) { return true; }, fn);
    }
    // fn(r) for the same pairs r, in the same order, without G's values (graph searches).
    template <class F>
    void for_each_neighbour(int p, F&& fn) const {
        neighbours<false>(p, nullptr, 0, fn);
    }
    // The same, but through each particle only if mark[k] != tick (then mark[k] = tick): a
    // search that has looked at all of a particle's pairs once need not again.
    template <class F>
    void for_each_neighbour_once(int p, std::uint32_t* mark, std::uint32_t tick, F&& fn) const {
        neighbours<true>(p, mark, tick, fn);
    }
    // The same for the pairs r with keep(r) only: G_rp is computed for those alone (the same
    // expression, so the same bits).
    template <class Keep, class F>
    void for_each_coupled_if(int p, Keep&& keep, F&& fn) const {
        coupled_if<false>(p, keep, fn);
    }
    // The factored matrix's diagonal and off-diagonal entries (K's with unit_factor, else G's).
    double factor_diagonal(int p) const {
        if (!unit_factor) return diagonal(p);
        const auto up = static_cast<std::size_t>(p);
        return (c[static_cast<std::size_t>(pi[up])] != 0.0 ? 1.0 : 0.0) +
               (c[static_cast<std::size_t>(pj[up])] != 0.0 ? 1.0 : 0.0);
    }
    template <class Keep, class F>
    void for_each_factor_coupled_if(int p, Keep&& keep, F&& fn) const {
        if (unit_factor)
            coupled_if<true>(p, keep, fn);
        else
            coupled_if<false>(p, keep, fn);
    }

  private:
    template <bool Once, class F>
    void neighbours(int p, std::uint32_t* mark, std::uint32_t tick, F&& fn) const {
        const auto up = static_cast<std::size_t>(p);
        for (const int k : {pi[up], pj[up]}) {
            const auto uk = static_cast<std::size_t>(k);
            if (c[uk] == 0.0) continue;
            if constexpr (Once) {
                if (mark[uk] == tick) continue;
                mark[uk] = tick;
            }
            for (int q = first[uk]; q < first[uk + 1]; ++q) {
                const int r = adj[static_cast<std::size_t>(q)];
                if (r != p) fn(r);
            }
        }
    }
    template <bool Unit, class Keep, class F>
    void coupled_if(int p, Keep&& keep, F&& fn) const {
        const auto up = static_cast<std::size_t>(p);
        for (const int k : {pi[up], pj[up]}) {
            const auto uk = static_cast<std::size_t>(k);
            if (c[uk] == 0.0) continue;
            const double sp = k == pi[up] ? 1.0 : -1.0;
            const double hc = Unit ? 1.0 : h * c[uk];
            for (int q = first[uk]; q < first[uk + 1]; ++q) {
                const int r = adj[static_cast<std::size_t>(q)];
                if (r == p || !keep(r)) continue;
                const auto ur = static_cast<std::size_t>(r);
                fn(r, hc * sp * adj_sign[static_cast<std::size_t>(q)] *
                          (tx[up] * tx[ur] + tz[up] * tz[ur]));
            }
        }
    }
};

// Cholesky factor L (A = L L') of a small dense SPD matrix in place: column-major k x k, the
// lower triangle read and overwritten. Plain loops in a fixed order (no FMA: the build has
// -ffp-contract=off), so the bits do not depend on the CPU. Eigen's LLT and triangular solves
// cost several times more on the 2-3 pair components that are most of a gouge's (their
// per-call set-up; measured with BM_GougeFrictionSolve). Returns false at a pivot not > 0.
//
// Column j is formed left-looking, column p < j at a time, as an update of the contiguous
// entries i >= j (a SIMD loop): entry (i, j) is still a_ij - l_i0 l_j0 - l_i1 l_j1 - ... in
// ascending p, each product and difference rounded as in a dot product over p, so the factor
// is the same bits as the entry-by-entry form.
//
// The factor and its solve take the order as a template argument where it is small
// (kFixedMax), a runtime one above: most of a gouge's dense components hold 2-8 pairs, where
// the loops' bounds and set-up cost more than their arithmetic. The operations and their order
// are the same for any K (each loop's body is fixed; unrolling and SIMD keep every entry's own
// sequence), so a factor is the same bits whichever form computes it.
namespace detail {
template <std::size_t K>  // K = 0: the order is `runtime`
inline bool small_cholesky_of(double* a, std::size_t runtime) {
    const std::size_t uk = K != 0 ? K : runtime;
    for (std::size_t j = 0; j < uk; ++j) {
        double* cj = a + j * uk;
        for (std::size_t p = 0; p < j; ++p) {
            const double* cp = a + p * uk;
            const double ljp = cp[j];
#pragma omp simd
            for (std::size_t i = j; i < uk; ++i) cj[i] -= cp[i] * ljp;
        }
        const double d = cj[j];
        if (!(d > 0.0)) return false;
        const double ljj = std::sqrt(d);
        cj[j] = ljj;
#pragma omp simd
        for (std::size_t i = j + 1; i < uk; ++i) cj[i] = cj[i] / ljj;
    }
    return true;
}
template <std::size_t K>
inline void small_cholesky_solve_of(const double* l, std::size_t runtime, double* x) {
    const std::size_t uk = K != 0 ? K : runtime;
    // Forward by columns (a SIMD update of the entries below): x_i is still x_i - l_i0 x_0 -
    // l_i1 x_1 - ... in ascending p, then divided, the same bits as by rows. The backward pass
    // stays a dot product by rows: by columns its differences would come in the other order.
    for (std::size_t p = 0; p < uk; ++p) {
        const double* cp = l + p * uk;
        const double xp = x[p] / cp[p];
        x[p] = xp;
#pragma omp simd
        for (std::size_t i = p + 1; i < uk; ++i) x[i] -= cp[i] * xp;
    }
    for (std::size_t i = uk; i-- > 0;) {
        double v = x[i];
        for (std::size_t p = i + 1; p < uk; ++p) v -= l[i * uk + p] * x[p];
        x[i] = v / l[i * uk + i];
    }
}
// f.template operator()<K>() for k = K in 2..kFixedMax, else f.template operator()<0>().
inline constexpr int kFixedMax = 8;
template <class F>
inline decltype(auto) with_order(int k, F&& f) {
    switch (k) {
        case 2:
            return f.template operator()<2>();
        case 3:
            return f.template operator()<3>();
        case 4:
            return f.template operator()<4>();
        case 5:
            return f.template operator()<5>();
        case 6:
            return f.template operator()<6>();
        case 7:
            return f.template operator()<7>();
        case 8:
            return f.template operator()<8>();
        default:
            return f.template operator()<0>();
    }
}
}  // namespace detail

inline bool small_cholesky(double* a, int k) {
    const auto uk = static_cast<std::size_t>(k);
    return detail::with_order(k,
                              [&]<std::size_t K>() { return detail::small_cholesky_of<K>(a, uk); });
}
// x <- (L L')^-1 x for the factor of small_cholesky().
inline void small_cholesky_solve(const double* l, int k, double* x) {
    const auto uk = static_cast<std::size_t>(k);
    detail::with_order(k, [&]<std::size_t K>() { detail::small_cholesky_solve_of<K>(l, uk, x); });
}

// The Newton matrix of one lsm solve, A = G_FF + shift I on the free pairs, factored block by
// block. Pairs couple only through a shared particle, so A is block diagonal over the
// connected components of the free pairs (two free pairs joined when they share a particle
// that friction can move): each component is factored and solved on its own, and its result
// depends on its own entries alone. A component of one pair is a division; up to kDenseMax
// pairs a dense Cholesky factor (small_cholesky: the same bits with or without
// -march=native); larger ones a sparse LDL' (SparseLdl) with their own AMD ordering; KLU's
// pivoted LU where the factor is not safely positive.
//
// Within a solve (the same G) the free set changes by a few pairs per Newton step: factor()
// dissolves only the components that lost a pair or touch a pair that joined, and forms and
// factors the new components there. A component is defined by the free set alone and its
// pairs are kept in ascending order, so a kept factor is the one a fresh factorization of
// the whole matrix would compute, bit for bit.
class BlockSpd {
  public:
    static constexpr int kDenseMax = 48;
    // Components are factored and solved on the threads when they hold at least
    // parallel_min_pairs() pairs (parallel.hpp; measured in docs/PERFORMANCE.md, "Threads").
    static constexpr int kSizeBins = FrictionCounters::kComponentBins;

    // A new G (new values, perhaps new pairs). The components of the last factor are carried
    // over as they are (their pairs and the free set they belong to), to be factored again by
    // the next factor() with the new values: forming a component costs a search, and a half
    // step later almost every component is still there. `remap`: old pair p is new pair
    // remap[p] (-1: gone); nullptr: the same pairs. A component that lost a pair is dissolved
    // (its other pairs seed new ones). This changes no result: a carried component holds
    // exactly the pairs a fresh search of the same free set would find (pairs couple through
    // particles with c != 0, which stay so), in the same ascending order, so its factor is the
    // one a fresh factorization computes, bit for bit; factor() reconciles the free set with
    // the next is_free() over every pair. The arenas are rebuilt compactly here.
    // `keep_factors` (only with remap nullptr): the factored matrix is the last solve's, bit for
    // bit (the caller checked: PairGraph::unit_factor, the same pairs, tangents and movable
    // particles, the same shift), so a carried component keeps its factor too; it is the one a
    // fresh factorization computes, for the same reason. (KLU's are factored again: its
    // refactorization reuses pivots.)
    // With the same pairs, every second call keeps the arenas as they are instead (every live
    // component is whole; the dissolved ones' storage waits for the next compaction): the
    // second half kick at an instant, which has the same contacts, then carries its components
    // in place.
    void begin_solve(const PairGraph& g, const std::vector<int>* remap, bool keep_factors = false) {
        const auto n = static_cast<std::size_t>(g.pairs);
        scale_ = g.factor_scale;
        keep_factors = keep_factors && remap == nullptr;
        seeds_.clear();
        stale_.clear();
        kept_.clear();
        if (remap == nullptr && compacted_last_ && in_.size() == n) {
            for (std::size_t b = 0; b < blocks_.size(); ++b) {
                const Block& blk = blocks_[b];
                if (!blk.live) continue;
                (keep_factors && blk.how != How::lu ? kept_ : stale_)
                    .push_back(static_cast<int>(b));
            }
            compacted_last_ = false;
            return;
        }
        compacted_last_ = true;
        next_comp_.assign(n, -1);
        next_in_.assign(n, 0);
        next_blocks_.clear();
        next_members_.clear();
        next_values_.clear();
        next_sparse_.clear();
        const auto mapped = [&](int p) {
            return remap ? (*remap)[static_cast<std::size_t>(p)] : p;
        };
        for (std::size_t b = 0; b < blocks_.size(); ++b) {
            const Block& old = blocks_[b];
            if (!old.live) continue;
            bool whole = true;
            for (int a = 0; a < old.size && whole; ++a)
                whole = mapped(members_[static_cast<std::size_t>(old.begin + a)]) >= 0;
            if (!whole) {  // still free, in no component: seeds for factor()'s search
                for (int a = 0; a < old.size; ++a) {
                    const int q = mapped(members_[static_cast<std::size_t>(old.begin + a)]);
                    if (q < 0) continue;
                    next_in_[static_cast<std::size_t>(q)] = 1;
                    seeds_.push_back(q);
                }
                continue;
            }
            Block blk;
            blk.begin = static_cast<int>(next_members_.size());
            blk.size = old.size;
            const int nb = static_cast<int>(next_blocks_.size());
            for (int a = 0; a < old.size; ++a) {
                const int q = mapped(members_[static_cast<std::size_t>(old.begin + a)]);
                next_members_.push_back(q);  // the map keeps the order: still ascending
                next_comp_[static_cast<std::size_t>(q)] = nb;
                next_in_[static_cast<std::size_t>(q)] = 1;
            }
            // Its factor's storage: the dense values' next stretch, or its own solver slot
            // (a sparse factor whose pattern holds keeps its analysis).
            const bool keep = keep_factors && old.how != How::lu;
            blk.values = static_cast<int>(next_values_.size());
            if (old.size > kDenseMax) {
                blk.solver = static_cast<int>(next_sparse_.size());
                next_sparse_.push_back(std::move(sparse_[static_cast<std::size_t>(old.solver)]));
            } else if (keep) {
                const double* v = values_.data() + old.values;
                next_values_.insert(next_values_.end(), v, v + old.size * old.size);
            } else {
                reserve_factor(blk, next_values_);  // a dense stretch (no solver slot)
            }
            if (keep) blk.how = old.how;
            next_blocks_.push_back(blk);
            (keep ? kept_ : stale_).push_back(nb);
        }
        // The solver slots no carried component holds, for the components to come.
        sparse_used_ = static_cast<int>(next_sparse_.size());
        for (auto& sb : sparse_)
            if (sb) next_sparse_.push_back(std::move(sb));
        std::swap(sparse_, next_sparse_);
        std::swap(blocks_, next_blocks_);
        std::swap(members_, next_members_);
        std::swap(values_, next_values_);
        std::swap(comp_, next_comp_);
        std::swap(in_, next_in_);
        live_count_ = static_cast<std::int64_t>(blocks_.size());
        local_.resize(n);
    }

    // Brings the factor to the free set given by is_free(p) of G. `candidates` (n of them)
    // lists the pairs whose membership may have changed since the last call (nullptr: any
    // pair). Components factored anew are listed in fresh(). Returns false if some component
    // could not be factored at all.
    template <class IsFree>
    bool factor(const PairGraph& g, IsFree&& is_free, const int* candidates, std::size_t n,
                double shift, FrictionCounters& cnt) {
        fresh_.clear();  // seeds_ may hold pairs set loose by begin_solve()
        if (!candidates) n = in_.size();
        for (std::size_t k = 0; k < n; ++k) {
            const int p = candidates ? candidates[k] : static_cast<int>(k);
            const auto up = static_cast<std::size_t>(p);
            const std::uint8_t now = is_free(p) ? 1 : 0;
            if (now == in_[up]) continue;
            if (in_[up]) {
                if (comp_[up] >= 0) dissolve(comp_[up]);
            } else {
                seeds_.push_back(p);
                if (live_count_ > 0)  // else nothing to dissolve (a solve's first factor)
                    g.for_each_neighbour(p, [&](int r) {
                        const auto ur = static_cast<std::size_t>(r);
                        if (comp_[ur] >= 0) dissolve(comp_[ur]);
                    });
            }
            in_[up] = now;
        }
        // New components by breadth-first search from the pairs set loose; each one's pairs
        // take the next stretch of the arena, its dense factor the next k x k values. A
        // particle's pairs are looked at once per search, from the first member that reaches
        // it (a later member through it would find them all taken): the same components.
        const std::uint32_t tick = next_search_tick(g);
        for (const int s : seeds_) {
            const auto us = static_cast<std::size_t>(s);
            if (!in_[us] || comp_[us] >= 0) continue;
            const int b = static_cast<int>(blocks_.size());
            Block blk;
            blk.begin = static_cast<int>(members_.size());
            members_.push_back(s);
            comp_[us] = b;
            for (std::size_t k = static_cast<std::size_t>(blk.begin); k < members_.size(); ++k)
                g.for_each_neighbour_once(members_[k], searched_.data(), tick, [&](int r) {
                    const auto ur = static_cast<std::size_t>(r);
                    if (!in_[ur] || comp_[ur] >= 0) return;
                    comp_[ur] = b;
                    members_.push_back(r);
                });
            blk.size = static_cast<int>(members_.size()) - blk.begin;
            if (blk.size > 1) std::sort(members_.begin() + blk.begin, members_.end());
            reserve_factor(blk, values_);
            blocks_.push_back(blk);
            ++live_count_;
            fresh_.push_back(b);
        }
        seeds_.clear();
        // The components carried over from the last solve that are still whole: their pairs
        // are unchanged, G's values are not.
        for (const int b : stale_)
            if (block(b).live) fresh_.push_back(b);
        stale_.clear();
        // Each new component is factored on its own (its entries, its own stretches of the
        // arenas, its pairs' slots of local_), so they may be factored on separate threads.
        const auto nfresh = static_cast<std::int64_t>(fresh_.size());
        std::size_t work = 0;
        large_.clear();
        for (const int b : fresh_) {
            work += static_cast<std::size_t>(block(b).size);
            if (block(b).size > kDenseMax) large_.push_back(b);
        }
        if (static_cast<std::int64_t>(work) >= parallel_min_pairs() && nfresh > 1) {
            const auto nlarge = static_cast<std::int64_t>(large_.size());
#pragma omp parallel
            {
                // The large components first, one at a time (a sparse LDL' of a few hundred
                // pairs costs what a few hundred small ones do: taken last, one would leave
                // the other thread waiting at the end), then the others in chunks.
#pragma omp for schedule(dynamic, 1) nowait
                for (std::int64_t f = 0; f < nlarge; ++f)
                    factor_block(large_[static_cast<std::size_t>(f)], g, shift);
#pragma omp for schedule(dynamic, 16)
                for (std::int64_t f = 0; f < nfresh; ++f) {
                    const int b = fresh_[static_cast<std::size_t>(f)];
                    if (block(b).size <= kDenseMax) factor_block(b, g, shift);
                }
            }
        } else {
            for (const int b : fresh_) factor_block(b, g, shift);
        }
        // Components whose Cholesky factor is not safely positive: KLU (one thread; none in
        // any run so far). Counts are added up in component order.
        bool ok = true;
        // (in locals, added to the counters at the end: through cnt every block was a load and
        // a store of each)
        std::array<std::int64_t, kSizeBins> sizes{};
        std::int64_t largest = cnt.largest_component, sparse_count = 0, counted = 0;
        const auto count = [&](const Block& blk) {
            ++sizes[static_cast<std::size_t>(size_bin(blk.size))];
            largest = std::max(largest, static_cast<std::int64_t>(blk.size));
            sparse_count += blk.size > kDenseMax ? 1 : 0;
            ++counted;
        };
        for (const int b : fresh_) {
            Block& blk = block(b);
            if (blk.how == How::lu) {
                blk.solver = sparse_slot();
                FrictionCounters lu;
                ok = factor_lu(blk, g, shift, lu) && ok;
                cnt.klu_factorizations += lu.klu_factorizations;
            }
            count(blk);
        }
        // The components that kept the last solve's factor (begin_solve's keep_factors) are
        // counted as factored: the counters are State, and a resumed run, which starts with no
        // factor to keep, factors them; what was kept is this process's (kept_total()).
        kept_live_ = 0;
        for (const int b : kept_)
            if (block(b).live) {
                count(block(b));
                ++kept_live_;
            }
        kept_total_ += kept_live_;
        kept_.clear();
        for (std::size_t bin = 0; bin < sizes.size(); ++bin) cnt.component_sizes[bin] += sizes[bin];
        cnt.largest_component = largest;
        cnt.component_factorizations_sparse += sparse_count;
        cnt.component_factorizations_dense += counted - sparse_count;
        cnt.components_reused += live_count_ - nfresh - kept_live_;
        return ok;
    }

    // x <- A_b^-1 x on the pairs of block b (x indexed by pair).
    void solve(int b, std::vector<double>& x) {
        Block& blk = block(b);
        const int* m = members_.data() + blk.begin;
        const int k = blk.size;
        if (blk.how == How::scalar) {
            const auto p = static_cast<std::size_t>(m[0]);
            x[p] = x[p] / values_[static_cast<std::size_t>(blk.values)] / scale_;
            return;
        }
        std::vector<double>& v = blk.how == How::dense ? dense_x_ : sparse(blk).x;
        v.resize(static_cast<std::size_t>(k));
        for (int a = 0; a < k; ++a)
            v[static_cast<std::size_t>(a)] = x[static_cast<std::size_t>(m[a])];
        if (blk.how == How::dense) {
            small_cholesky_solve(values_.data() + blk.values, k, v.data());
        } else if (blk.how == How::sparse) {
            sparse(blk).ldl.solve(v);
        } else {
            sparse(blk).klu.solve(v);
        }
        for (int a = 0; a < k; ++a)
            x[static_cast<std::size_t>(m[a])] = v[static_cast<std::size_t>(a)] / scale_;
    }
    // solve() for many blocks, each after prepare(b) (which sets its pairs' rows of x), on the
    // threads when they hold many pairs (each block reads and writes only its own pairs' rows
    // of x, so the result is the same).
    void solve_all(const std::vector<int>& blocks, std::vector<double>& x) {
        solve_all(blocks, x, [](int) {});
    }
    template <class Prepare>
    void solve_all(const std::vector<int>& blocks, std::vector<double>& x, Prepare&& prepare) {
        std::size_t work = 0;
        for (const int b : blocks) work += static_cast<std::size_t>(block(b).size);
        const auto nb = static_cast<std::int64_t>(blocks.size());
        if (static_cast<std::int64_t>(work) >= parallel_min_pairs()) {
#pragma omp parallel
            {
                std::vector<double> local_x;  // the dense blocks' scratch, one per thread
#pragma omp for schedule(dynamic, 32)
                for (std::int64_t k = 0; k < nb; ++k) {
                    const int b = blocks[static_cast<std::size_t>(k)];
                    prepare(b);
                    solve_with(b, x, local_x);
                }
            }
        } else {
            for (const int b : blocks) {
                prepare(b);
                solve(b, x);
            }
        }
    }

    const std::vector<int>& fresh() const {
        return fresh_;
    }
    // Whether the last factor() factored or kept (from the last solve) some component.
    bool factored_any() const {
        return !fresh_.empty() || kept_live_ > 0;
    }
    // Components that kept the last solve's factor, over this object's life (not State).
    std::int64_t kept_total() const {
        return kept_total_;
    }
    int block_of(int p) const {
        return comp_[static_cast<std::size_t>(p)];
    }
    // The pairs of block b, ascending: [begin, end).
    const int* members_begin(int b) const {
        return members_.data() + blocks_[static_cast<std::size_t>(b)].begin;
    }
    const int* members_end(int b) const {
        const Block& blk = blocks_[static_cast<std::size_t>(b)];
        return members_.data() + blk.begin + blk.size;
    }
    // Every block of the current factor, in no particular order (results do not depend on it).
    template <class F>
    void for_each_block(F&& f) const {
        for (std::size_t b = 0; b < blocks_.size(); ++b)
            if (blocks_[b].live) f(static_cast<int>(b));
    }
    std::size_t block_slots() const {
        return blocks_.size();
    }

    // AMD analyses of components above kDenseMax pairs: one where a factored component's
    // pattern differs from the last one its solver slot analysed.
    std::int64_t analyses() const {
        std::int64_t total = 0;
        for (const auto& sb : sparse_) total += sb->ldl.analyses();
        return total;
    }

  private:
    enum class How : std::uint8_t { scalar, dense, sparse, lu };
    struct Block {
        int begin = 0;  // its pairs: members_[begin, begin + size), ascending
        int size = 0;
        int values = 0;   // scalar: the diagonal, dense: the Cholesky factor (k x k, column
                          // major) at values_[values]
        int solver = -1;  // sparse and LU: its slot in sparse_
        How how = How::scalar;
        bool live = true;
    };
    // A large (or not safely positive) component's factor and matrix, kept from solve to solve
    // so that their storage is reused.
    struct SparseBlock {
        std::vector<int> ap, ai;  // the component's matrix, local indices, both triangles
        std::vector<double> ax, x;
        std::vector<std::pair<int, double>> column;  // scratch: one column, before sorting
        SparseLdl ldl;
        Klu klu;
    };

    Block& block(int b) {
        return blocks_[static_cast<std::size_t>(b)];
    }
    SparseBlock& sparse(const Block& blk) {
        return *sparse_[static_cast<std::size_t>(blk.solver)];
    }
    int sparse_slot() {
        if (static_cast<std::size_t>(sparse_used_) == sparse_.size())
            sparse_.push_back(std::make_unique<SparseBlock>());
        return sparse_used_++;
    }
    // Room for a block's factor: k x k values of the arena, or a large block's solver slot.
    void reserve_factor(Block& blk, std::vector<double>& values) {
        blk.values = static_cast<int>(values.size());
        if (blk.size <= kDenseMax)
            values.resize(values.size() +
                          static_cast<std::size_t>(blk.size) * static_cast<std::size_t>(blk.size));
        else
            blk.solver = sparse_slot();
    }
    // The block's pairs are set loose (still free, in no component) and seed new components.
    void dissolve(int b) {
        Block& blk = block(b);
        for (int a = 0; a < blk.size; ++a) {
            const int p = members_[static_cast<std::size_t>(blk.begin + a)];
            comp_[static_cast<std::size_t>(p)] = -1;
            seeds_.push_back(p);
        }
        blk.live = false;
        --live_count_;
    }

    // A tick no particle's mark holds: searched_ sized to the graph's particles (a new
    // particle's mark is 0, which no tick is).
    std::uint32_t next_search_tick(const PairGraph& g) {
        const auto np = static_cast<std::size_t>(g.particles);
        if (searched_.size() < np) searched_.resize(np, 0);
        if (++search_tick_ == 0) {  // wrapped
            std::fill(searched_.begin(), searched_.end(), 0);
            search_tick_ = 1;
        }
        return search_tick_;
    }

    static int size_bin(int k) {
        // bin b holds sizes 2^b ... 2^(b+1) - 1, the last one everything above
        const int bin = static_cast<int>(std::bit_width(static_cast<unsigned>(k))) - 1;
        return std::min(bin, kSizeBins - 1);
    }

    void solve_with(int b, std::vector<double>& x, std::vector<double>& scratch) {
        Block& blk = block(b);
        if (blk.how != How::dense) {
            solve(b, x);  // scalar: no scratch; sparse and LU: their own
            return;
        }
        const int* m = members_.data() + blk.begin;
        const int k = blk.size;
        scratch.resize(static_cast<std::size_t>(k));
        for (int a = 0; a < k; ++a)
            scratch[static_cast<std::size_t>(a)] = x[static_cast<std::size_t>(m[a])];
        small_cholesky_solve(values_.data() + blk.values, k, scratch.data());
        for (int a = 0; a < k; ++a)
            x[static_cast<std::size_t>(m[a])] = scratch[static_cast<std::size_t>(a)] / scale_;
    }

    // Factors block b; a factor that is not safely positive is left as How::lu for
    // factor_lu().
    void factor_block(int b, const PairGraph& g, double shift) {
        Block& blk = block(b);
        const int* m = members_.data() + blk.begin;
        const int k = blk.size;
        double* l = values_.data() + blk.values;
        if (k == 1) {  // the diagonal alone
            blk.how = How::scalar;
            l[0] = g.factor_diagonal(m[0]) + shift;
            if (!(l[0] > 0.0)) blk.how = How::lu;
            return;
        }
        for (int a = 0; a < k; ++a) local_[static_cast<std::size_t>(m[a])] = a;
        const auto uk = static_cast<std::size_t>(k);
        if (k <= kDenseMax) {
            std::fill(l, l + uk * uk, 0.0);
            for (int a = 0; a < k; ++a) {
                const auto ua = static_cast<std::size_t>(a);
                l[ua * uk + ua] = g.factor_diagonal(m[a]) + shift;
                // The lower triangle is read: only its entries are computed.
                g.for_each_factor_coupled_if(
                    m[a],
                    [&](int r) {
                        const auto ur = static_cast<std::size_t>(r);
                        return comp_[ur] == b && local_[ur] > a;
                    },
                    [&](int r, double v) {
                        l[ua * uk + static_cast<std::size_t>(local_[static_cast<std::size_t>(r)])] =
                            v;
                    });
            }
            blk.how = How::lu;
            if (small_cholesky(l, k)) {
                double dmin = std::numeric_limits<double>::infinity(), dmax = 0.0;
                for (std::size_t j = 0; j < uk; ++j) {
                    const double d = l[j * uk + j] * l[j * uk + j];  // D of the LDL' factor
                    dmin = std::min(dmin, d);
                    dmax = std::max(dmax, d);
                }
                if (dmin > 1e-13 * dmax) blk.how = How::dense;
            }
            return;
        }
        SparseBlock& sb = sparse(blk);
        component_matrix(blk, b, g, shift, sb);
        blk.how = sb.ldl.factor(k, sb.ap, sb.ai, sb.ax) ? How::sparse : How::lu;
    }
    // The component's own matrix (both triangles, rows sorted), for the sparse LDL' or KLU.
    void component_matrix(const Block& blk, int b, const PairGraph& g, double shift,
                          SparseBlock& sb) {
        const int* m = members_.data() + blk.begin;
        const int k = blk.size;
        for (int a = 0; a < k; ++a) local_[static_cast<std::size_t>(m[a])] = a;
        sb.ap.assign(1, 0);
        sb.ai.clear();
        sb.ax.clear();
        for (int a = 0; a < k; ++a) {
            sb.column.assign(1, {a, g.factor_diagonal(m[a]) + shift});
            g.for_each_factor_coupled_if(
                m[a], [&](int r) { return comp_[static_cast<std::size_t>(r)] == b; },
                [&](int r, double v) {
                    sb.column.emplace_back(local_[static_cast<std::size_t>(r)], v);
                });
            std::sort(sb.column.begin(), sb.column.end(),
                      [](const auto& x, const auto& y) { return x.first < y.first; });
            for (const auto& [row, v] : sb.column) {
                sb.ai.push_back(row);
                sb.ax.push_back(v);
            }
            sb.ap.push_back(static_cast<int>(sb.ai.size()));
        }
    }
    // KLU's pivoted LU of block b (blk.solver set). Returns false if it is singular.
    bool factor_lu(Block& blk, const PairGraph& g, double shift, FrictionCounters& cnt) {
        const int b = static_cast<int>(&blk - blocks_.data());
        SparseBlock& sb = sparse(blk);
        component_matrix(blk, b, g, shift, sb);
        sb.klu.analyze(blk.size, sb.ap, sb.ai);
        return sb.klu.factor(sb.ax, cnt);
    }

    std::vector<Block> blocks_;   // this solve's blocks (dissolved ones not live)
    std::vector<int> members_;    // the blocks' pairs
    std::vector<double> values_;  // the scalar and dense blocks' factors
    std::vector<std::unique_ptr<SparseBlock>> sparse_;       // the large blocks' factors
    std::vector<std::unique_ptr<SparseBlock>> next_sparse_;  // begin_solve() scratch
    int sparse_used_ = 0;                                    // ... slots taken in this solve
    double scale_ = 1.0;  // PairGraph::factor_scale: A = scale_ x the factored matrix
    std::int64_t live_count_ = 0;
    std::vector<int> fresh_;               // blocks factored by the last factor()
    std::vector<int> large_;               // ... of them, those above kDenseMax pairs
    std::vector<int> comp_;                // per pair: its block, -1 if none
    std::vector<std::uint8_t> in_;         // per pair: free in the current factor
    std::vector<int> local_;               // per pair: its index within its block
    std::vector<int> seeds_;               // factor(): pairs set loose
    std::vector<std::uint32_t> searched_;  // ... per particle: the search that looked at it
    std::uint32_t search_tick_ = 0;
    std::vector<int> stale_;      // begin_solve(): carried blocks, to be factored again
    std::vector<int> kept_;       // ... carried blocks that keep their factor
    std::int64_t kept_live_ = 0;  // factor(): of those, still whole
    std::int64_t kept_total_ = 0;
    bool compacted_last_ = true;      // begin_solve(): the last call rebuilt the arenas
    std::vector<Block> next_blocks_;  // begin_solve() scratch: the compacted arenas
    std::vector<int> next_members_, next_comp_;
    std::vector<double> next_values_;
    std::vector<std::uint8_t> next_in_;
    std::vector<double> dense_x_;  // solve(): a dense block's right side
};

}  // namespace lsm
