// The factorizations of the lsm friction solve (friction_lsm.cpp): its Newton system by the
// components of its free pairs (BlockSpd: dense Cholesky or CHOLMOD's LDL' per component), and
// KLU's pivoted LU as the fallback. Header-only
// so that the unit tests can check them directly (tests/unit/test_friction.cpp).
#pragma once

#include <cholmod.h>
#include <klu.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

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

// CHOLMOD's simplicial LDL' of a component of the lsm Newton system, analysed and factored
// once (a component's pattern rarely returns: an analysis cache by pattern did not pay even
// for the whole system): one cholmod_analyze (AMD, postordered, one method, no METIS) and one
// cholmod_factorize. The component's matrix is symmetric positive definite (G_FF plus the
// shift), so it needs no pivoting and its factor depends only on its values and pattern:
// nothing carries over from one solve to the next that the State does not determine. A factor
// whose D is not safely positive (G is singular where contact loops make constraints
// redundant, and the shift is only 1e-12 of the largest diagonal) is reported so that the
// caller falls back to KLU with pivoting.
class LdlOnce {
  public:
    LdlOnce() {
        cholmod_start(&common_);
        common_.print = 0;
        common_.supernodal = CHOLMOD_SIMPLICIAL;
        common_.final_ll = 0;
        common_.nmethods = 1;
        common_.method[0].ordering = CHOLMOD_AMD;
        common_.postorder = 1;
    }
    ~LdlOnce() {
        release();
        for (cholmod_dense** d : {&x_, &y_, &e_})
            if (*d) cholmod_free_dense(d, &common_);
        cholmod_finish(&common_);
    }
    LdlOnce(const LdlOnce&) = delete;
    LdlOnce& operator=(const LdlOnce&) = delete;

    // a: both triangles, rows sorted (the upper one is read). Returns false if the factor is
    // not usable: D not safely positive (min D <= 1e-13 max D).
    bool factor(int n, std::vector<int>& ap, std::vector<int>& ai, std::vector<double>& ax) {
        release();
        n_ = n;
        cholmod_sparse a{};
        a.nrow = a.ncol = static_cast<std::size_t>(n);
        a.nzmax = ai.size();
        a.p = ap.data();
        a.i = ai.data();
        a.x = ax.data();
        a.stype = 1;
        a.itype = CHOLMOD_INT;
        a.xtype = CHOLMOD_REAL;
        a.dtype = CHOLMOD_DOUBLE;
        a.sorted = 1;
        a.packed = 1;
        l_ = cholmod_analyze(&a, &common_);
        if (!l_) throw std::runtime_error("CHOLMOD analysis failed");
        if (!cholmod_factorize(&a, l_, &common_) || common_.status != CHOLMOD_OK || l_->is_ll)
            return false;
        const auto* lp = static_cast<const int*>(l_->p);
        const auto* lx = static_cast<const double*>(l_->x);
        double dmin = std::numeric_limits<double>::infinity(), dmax = 0.0;
        for (int j = 0; j < n_; ++j) {
            dmin = std::min(dmin, lx[lp[j]]);
            dmax = std::max(dmax, lx[lp[j]]);
        }
        return dmin > 1e-13 * dmax;
    }
    void solve(std::vector<double>& b) {
        cholmod_dense rhs{};
        rhs.nrow = static_cast<std::size_t>(n_);
        rhs.ncol = 1;
        rhs.nzmax = rhs.d = static_cast<std::size_t>(n_);
        rhs.x = b.data();
        rhs.xtype = CHOLMOD_REAL;
        rhs.dtype = CHOLMOD_DOUBLE;
        if (!cholmod_solve2(CHOLMOD_A, l_, &rhs, nullptr, &x_, nullptr, &y_, &e_, &common_))
            throw std::runtime_error("CHOLMOD solve failed (out of memory)");
        const auto* x = static_cast<const double*>(x_->x);
        std::copy(x, x + n_, b.begin());
    }

  private:
    void release() {
        if (l_) cholmod_free_factor(&l_, &common_);
    }
    cholmod_common common_{};
    cholmod_factor* l_ = nullptr;
    cholmod_dense *x_ = nullptr, *y_ = nullptr, *e_ = nullptr;
    int n_ = 0;
};

// The Newton matrix of one lsm solve, A = G_FF + shift I on the free rows and the identity on
// the others, factored block by block. Pairs couple only through a shared particle, so A is
// block diagonal over the connected components of the free pairs (two free pairs joined when
// their entry of G is not zero): each component is factored and solved on its own, and its
// result depends on its own entries alone. A component of one pair is a division; up to
// kDenseMax pairs a dense Cholesky factor (Eigen's LLT, scalar code: the same bits with or
// without -march=native); larger ones CHOLMOD's LDL' with their own AMD ordering; KLU's pivoted
// LU where the factor is not safely positive.
// Within a solve (the same G) the free set changes by a few pairs per Newton step: factor()
// dissolves only the components that lost a pair or touch a pair that joined, and forms and
// factors the new components there. A component is defined by the free set alone and its
// pairs are kept in ascending order, so a kept factor is the one a fresh factorization of
// the whole matrix would compute, bit for bit.
class BlockSpd {
  public:
    static constexpr int kDenseMax = 48;
    // Pairs to factor or solve at or above which the components are spread over the threads.
    // Measured with 2,048 on a shared 2-core box (load average 8): BM_GougeFrictionSolve at
    // 5,708 pairs took 2.8 ms on 1 thread and 49 ms on 2 (each of the ~5 fork-joins per solve
    // waits for a core), a 300-unit gouge run 11 s against 99 s. So friction stays on one
    // thread below the step's own threshold (kParallelMinItems, forces.hpp).
    static constexpr std::size_t kParallelMinPairs = 32768;
    static constexpr int kSizeBins = FrictionCounters::kComponentBins;

    // A new G with n pairs: every component is dissolved.
    void begin_solve(int n) {
        for (std::size_t b = 0; b < blocks_.size(); ++b)
            if (live_[b]) dissolve(static_cast<int>(b));
        seeds_.clear();
        comp_.assign(static_cast<std::size_t>(n), -1);
        in_.assign(static_cast<std::size_t>(n), 0);
        local_.resize(static_cast<std::size_t>(n));
    }

    // Brings the factor to the free set `free_rows` (per pair, 1 = free) of the symmetric CSC
    // matrix G (ap, ai, ax; both triangles, rows sorted). Components factored anew are listed
    // in fresh(). Returns false if some component could not be factored at all.
    bool factor(const int* ap, const int* ai, const double* ax,
                const std::vector<std::uint8_t>& free_rows, double shift, FrictionCounters& cnt) {
        fresh_.clear();
        seeds_.clear();
        const auto n = static_cast<int>(in_.size());
        for (int p = 0; p < n; ++p) {
            const auto up = static_cast<std::size_t>(p);
            if (free_rows[up] == in_[up]) continue;
            if (in_[up]) {
                if (comp_[up] >= 0) dissolve(comp_[up]);
            } else {
                seeds_.push_back(p);
                if (live_count_ > 0)  // else nothing to dissolve (a solve's first factor)
                    for (int q = ap[p]; q < ap[p + 1]; ++q) {
                        const auto r = static_cast<std::size_t>(ai[q]);
                        if (ax[q] != 0.0 && comp_[r] >= 0) dissolve(comp_[r]);
                    }
            }
            in_[up] = free_rows[up];
        }
        // New components by breadth-first search from the pairs set loose.
        for (const int s : seeds_) {
            const auto us = static_cast<std::size_t>(s);
            if (!in_[us] || comp_[us] >= 0) continue;
            const int b = acquire();
            Block& blk = blocks_[static_cast<std::size_t>(b)];
            blk.members.assign(1, s);
            comp_[us] = b;
            for (std::size_t k = 0; k < blk.members.size(); ++k) {
                const int c = blk.members[k];
                for (int q = ap[c]; q < ap[c + 1]; ++q) {
                    const auto r = static_cast<std::size_t>(ai[q]);
                    if (ax[q] == 0.0 || !in_[r] || comp_[r] >= 0) continue;
                    comp_[r] = b;
                    blk.members.push_back(ai[q]);
                }
            }
            std::sort(blk.members.begin(), blk.members.end());
            fresh_.push_back(b);
        }
        // Each new component is factored on its own (its entries, its block's storage, its
        // pairs' slots of local_), so they may be factored on separate threads; the counts are
        // added up afterwards in component order.
        const auto nfresh = static_cast<std::int64_t>(fresh_.size());
        std::size_t work = 0;
        for (const int b : fresh_) work += blocks_[static_cast<std::size_t>(b)].members.size();
        if (work >= kParallelMinPairs && nfresh > 1) {
#pragma omp parallel for schedule(dynamic, 16)
            for (std::int64_t f = 0; f < nfresh; ++f) {
                const int b = fresh_[static_cast<std::size_t>(f)];
                factor_block(blocks_[static_cast<std::size_t>(b)], b, ap, ai, ax, shift);
            }
        } else {
            for (const int b : fresh_)
                factor_block(blocks_[static_cast<std::size_t>(b)], b, ap, ai, ax, shift);
        }
        bool ok = true;
        for (const int b : fresh_) {
            const Block& blk = blocks_[static_cast<std::size_t>(b)];
            const auto k = static_cast<std::int64_t>(blk.members.size());
            ++cnt.component_sizes[size_bin(static_cast<int>(k))];
            cnt.largest_component = std::max(cnt.largest_component, k);
            if (k > kDenseMax) {
                ++cnt.component_factorizations_sparse;
                ++analyses_;
            } else {
                ++cnt.component_factorizations_dense;
            }
            cnt.klu_factorizations += blk.lu_factorizations;
            ok = ok && blk.ok;
        }
        cnt.components_reused += live_count_ - nfresh;
        return ok;
    }

    // x <- A_b^-1 x on the pairs of block b (x indexed by pair).
    void solve(int b, std::vector<double>& x) {
        Block& blk = blocks_[static_cast<std::size_t>(b)];
        const auto k = static_cast<int>(blk.members.size());
        if (blk.how == How::scalar) {
            const auto p = static_cast<std::size_t>(blk.members[0]);
            x[p] = x[p] / blk.l[0];
            return;
        }
        blk.x.resize(static_cast<std::size_t>(k));
        for (int a = 0; a < k; ++a)
            blk.x[static_cast<std::size_t>(a)] =
                x[static_cast<std::size_t>(blk.members[static_cast<std::size_t>(a)])];
        if (blk.how == How::dense) {
            const Eigen::Map<const Eigen::MatrixXd> l(blk.l.data(), k, k);
            Eigen::Map<Eigen::VectorXd> v(blk.x.data(), k);
            l.triangularView<Eigen::Lower>().solveInPlace(v);
            l.triangularView<Eigen::Lower>().transpose().solveInPlace(v);
        } else if (blk.how == How::sparse) {
            blk.ldl->solve(blk.x);
        } else {
            blk.klu->solve(blk.x);
        }
        for (int a = 0; a < k; ++a)
            x[static_cast<std::size_t>(blk.members[static_cast<std::size_t>(a)])] =
                blk.x[static_cast<std::size_t>(a)];
    }

    const std::vector<int>& fresh() const {
        return fresh_;
    }
    int block_of(int p) const {
        return comp_[static_cast<std::size_t>(p)];
    }
    const std::vector<int>& members(int b) const {
        return blocks_[static_cast<std::size_t>(b)].members;
    }
    // Every block of the current factor, in no particular order (results do not depend on it).
    template <class F>
    void for_each_block(F&& f) const {
        for (std::size_t b = 0; b < blocks_.size(); ++b)
            if (live_[b]) f(static_cast<int>(b));
    }
    std::size_t block_slots() const {
        return blocks_.size();
    }

    // CHOLMOD analyses of components (each component above kDenseMax pairs is analysed when
    // factored).
    std::int64_t analyses() const {
        return analyses_;
    }

  private:
    enum class How : std::uint8_t { scalar, dense, sparse, lu };
    struct Block {
        std::vector<int> members;  // pairs, ascending
        How how = How::scalar;
        std::vector<double> l;    // scalar: the diagonal; dense: the Cholesky factor (k x k)
        std::vector<int> ap, ai;  // sparse and LU: the component's matrix, local indices
        std::vector<double> ax, x;
        std::unique_ptr<LdlOnce> ldl;
        std::unique_ptr<Klu> klu;
        bool ok = true;                      // factor_block(): factored
        std::int64_t lu_factorizations = 0;  // ... KLU factorizations it took
    };

    int acquire() {
        int b;
        if (!pool_.empty()) {
            b = pool_.back();
            pool_.pop_back();
        } else {
            blocks_.emplace_back();
            live_.push_back(0);
            b = static_cast<int>(blocks_.size()) - 1;
        }
        live_[static_cast<std::size_t>(b)] = 1;
        ++live_count_;
        return b;
    }
    // The block's pairs are set loose (still free, in no component) and seed new components.
    void dissolve(int b) {
        Block& blk = blocks_[static_cast<std::size_t>(b)];
        for (const int p : blk.members) {
            comp_[static_cast<std::size_t>(p)] = -1;
            seeds_.push_back(p);
        }
        blk.members.clear();
        live_[static_cast<std::size_t>(b)] = 0;
        --live_count_;
        pool_.push_back(b);
    }

    static int size_bin(int k) {
        int bin = 0;
        while (bin + 1 < kSizeBins && (k >> (bin + 1)) > 0) ++bin;
        return bin;  // bin b holds sizes 2^b ... 2^(b+1) - 1, the last one everything above
    }

    // Factors block b (its members set); the outcome is left in blk.ok and blk.how.
    void factor_block(Block& blk, int b, const int* ap, const int* ai, const double* ax,
                      double shift) {
        blk.ok = true;
        blk.lu_factorizations = 0;
        const int* m = blk.members.data();
        const auto k = static_cast<int>(blk.members.size());
        if (k == 1) {  // the diagonal alone
            blk.how = How::scalar;
            blk.l.resize(1);
            for (int q = ap[m[0]]; q < ap[m[0] + 1]; ++q)
                if (ai[q] == m[0]) blk.l[0] = ax[q] + shift;
            if (blk.l[0] > 0.0) return;
        }
        for (int a = 0; a < k; ++a) local_[static_cast<std::size_t>(m[a])] = a;
        if (k > 1 && k <= kDenseMax) {
            blk.l.assign(static_cast<std::size_t>(k) * static_cast<std::size_t>(k), 0.0);
            for (int a = 0; a < k; ++a)
                for (int q = ap[m[a]]; q < ap[m[a] + 1]; ++q) {
                    const int r = ai[q];
                    if (comp_[static_cast<std::size_t>(r)] != b) continue;
                    const int row = local_[static_cast<std::size_t>(r)];
                    if (row < a) continue;  // the lower triangle is read
                    blk.l[static_cast<std::size_t>(a) * static_cast<std::size_t>(k) +
                          static_cast<std::size_t>(row)] = ax[q] + (r == m[a] ? shift : 0.0);
                }
            Eigen::Map<Eigen::MatrixXd> a(blk.l.data(), k, k);
            Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(a);
            if (llt.info() == Eigen::Success) {
                double dmin = std::numeric_limits<double>::infinity(), dmax = 0.0;
                for (int j = 0; j < k; ++j) {
                    const double d = a(j, j) * a(j, j);  // D of the LDL' factor
                    dmin = std::min(dmin, d);
                    dmax = std::max(dmax, d);
                }
                if (dmin > 1e-13 * dmax) {
                    blk.how = How::dense;
                    return;
                }
            }
        }
        // The component's own matrix (both triangles), for CHOLMOD or KLU.
        blk.ap.assign(1, 0);
        blk.ai.clear();
        blk.ax.clear();
        for (int a = 0; a < k; ++a) {
            for (int q = ap[m[a]]; q < ap[m[a] + 1]; ++q) {
                const int r = ai[q];
                if (comp_[static_cast<std::size_t>(r)] != b) continue;
                blk.ai.push_back(local_[static_cast<std::size_t>(r)]);
                blk.ax.push_back(ax[q] + (r == m[a] ? shift : 0.0));
            }
            blk.ap.push_back(static_cast<int>(blk.ai.size()));
        }
        if (k > kDenseMax) {
            if (!blk.ldl) blk.ldl = std::make_unique<LdlOnce>();
            if (blk.ldl->factor(k, blk.ap, blk.ai, blk.ax)) {
                blk.how = How::sparse;
                return;
            }
        }
        if (!blk.klu) blk.klu = std::make_unique<Klu>();
        blk.klu->analyze(k, blk.ap, blk.ai);
        blk.how = How::lu;
        FrictionCounters lu;
        blk.ok = blk.klu->factor(blk.ax, lu);
        blk.lu_factorizations = lu.klu_factorizations;
    }

    std::vector<Block> blocks_;
    std::vector<std::uint8_t> live_;  // per block: part of the current factor
    std::int64_t live_count_ = 0;
    std::vector<int> pool_;         // blocks not in use
    std::vector<int> fresh_;        // blocks factored by the last factor()
    std::vector<int> comp_;         // per pair: its block, -1 if none
    std::vector<std::uint8_t> in_;  // per pair: free in the current factor
    std::vector<int> local_;        // per pair: its index within its block
    std::vector<int> seeds_;        // factor(): pairs set loose
    std::int64_t analyses_ = 0;
};

}  // namespace lsm
