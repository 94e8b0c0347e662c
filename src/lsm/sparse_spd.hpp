// The two sparse factorizations of the lsm friction solve (friction_lsm.cpp): LDL' for its
// symmetric positive definite Newton systems, and KLU's pivoted LU as the fallback. Header-only
// so that the unit tests can check them directly (tests/unit/test_friction.cpp).
#pragma once

#include <cholmod.h>
#include <klu.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <utility>
#include <vector>

#include "lsm/state.hpp"

namespace lsm {

// RAII wrapper of KLU's C API, the fallback of Ldl: analyze once per pattern, factor, then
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

// RAII wrapper of CHOLMOD's simplicial LDL' factorization. The matrix of a Newton solve is
// symmetric positive definite: G_FF + shift on the free rows, identity on the others, and G
// is symmetric PSD (Eq. 55's coupling). So it needs no pivoting, and its factor depends only
// on the values and on the fill-reducing ordering, which depends only on the pattern (AMD,
// one method, no METIS). Unlike klu_refactor's pivot order, nothing carries over from one
// step to the next that the State does not determine: the ordering is kept as long as the
// pattern holds, across steps, and a resumed run still repeats the uninterrupted one bit for
// bit. LDL' also does half the work of LU. A factor whose D is not safely positive (G is
// singular where contact loops make constraints redundant, and the shift is only 1e-12 of the
// largest diagonal) is reported so that the caller falls back to KLU with pivoting.
class Ldl {
  public:
    Ldl() {
        cholmod_start(&common_);
        common_.print = 0;  // failures are reported through the return values and counted
        common_.supernodal = CHOLMOD_SIMPLICIAL;
        common_.final_ll = 0;  // LDL': no square roots, D read directly
        common_.nmethods = 1;
    }
    ~Ldl() {
        release();
        cholmod_finish(&common_);
    }
    Ldl(const Ldl&) = delete;
    Ldl& operator=(const Ldl&) = delete;

    // The pattern of a (both triangles, rows sorted in each column).
    void analyze(int n, const std::vector<int>& ap, const std::vector<int>& ai) {
        release();
        n_ = n;
        // 1. The fill-reducing order: AMD, postordered by the elimination tree.
        cholmod_sparse a = header(n, ap, ai);
        common_.method[0].ordering = CHOLMOD_AMD;
        common_.postorder = 1;
        cholmod_factor* order = cholmod_analyze(&a, &common_);
        if (!order) throw std::runtime_error("CHOLMOD ordering failed");
        const auto* perm = static_cast<const int*>(order->Perm);
        perm_.assign(perm, perm + n);
        cholmod_free_factor(&order, &common_);
        // 2. B = the upper triangle of A(perm, perm), built here once per pattern, so that each
        // factorization reads B as it is; cholmod_factorize would otherwise permute and
        // transpose A twice per call (measured: 18 % of a gouge run).
        std::vector<int> inverse(static_cast<std::size_t>(n));
        for (int k = 0; k < n; ++k)
            inverse[static_cast<std::size_t>(perm_[static_cast<std::size_t>(k)])] = k;
        // Counting sort by column of B, then each (short) column by row.
        bp_.assign(static_cast<std::size_t>(n) + 1, 0);
        for (int c = 0; c < n; ++c)
            for (int q = ap[static_cast<std::size_t>(c)]; q < ap[static_cast<std::size_t>(c) + 1];
                 ++q) {
                const int r = ai[static_cast<std::size_t>(q)];
                if (r > c) continue;  // G is exactly symmetric: the upper triangle is all of it
                const int col = std::max(inverse[static_cast<std::size_t>(r)],
                                         inverse[static_cast<std::size_t>(c)]);
                ++bp_[static_cast<std::size_t>(col) + 1];
            }
        for (int c = 0; c < n; ++c)
            bp_[static_cast<std::size_t>(c) + 1] += bp_[static_cast<std::size_t>(c)];
        const auto nnz = static_cast<std::size_t>(bp_[static_cast<std::size_t>(n)]);
        std::vector<std::array<int, 3>> e(nnz);  // (row in B, entry of A, its column), by column
        std::vector<int> fill(bp_.begin(), bp_.end() - 1);
        for (int c = 0; c < n; ++c)
            for (int q = ap[static_cast<std::size_t>(c)]; q < ap[static_cast<std::size_t>(c) + 1];
                 ++q) {
                const int r = ai[static_cast<std::size_t>(q)];
                if (r > c) continue;
                const int i = inverse[static_cast<std::size_t>(r)];
                const int j = inverse[static_cast<std::size_t>(c)];
                e[static_cast<std::size_t>(fill[static_cast<std::size_t>(std::max(i, j))]++)] = {
                    std::min(i, j), q, c};
            }
        bi_.resize(nnz);
        source_.resize(nnz);
        source_col_.resize(nnz);
        for (int c = 0; c < n; ++c) {
            const auto begin = e.begin() + bp_[static_cast<std::size_t>(c)];
            const auto end = e.begin() + bp_[static_cast<std::size_t>(c) + 1];
            std::sort(begin, end);
        }
        for (std::size_t q = 0; q < nnz; ++q) {
            bi_[q] = e[q][0];
            source_[q] = e[q][1];
            source_col_[q] = e[q][2];
        }
        bx_.assign(e.size(), 0.0);
        // Both triangles of B by column, for update(). Column c receives its rows <= c while
        // column c of B is read and its rows > c later, in order: each column comes out sorted.
        sym_p_.assign(static_cast<std::size_t>(n) + 1, 0);
        for (int j = 0; j < n; ++j)
            for (int q = bp_[static_cast<std::size_t>(j)]; q < bp_[static_cast<std::size_t>(j) + 1];
                 ++q) {
                const int i = bi_[static_cast<std::size_t>(q)];
                ++sym_p_[static_cast<std::size_t>(j) + 1];
                if (i != j) ++sym_p_[static_cast<std::size_t>(i) + 1];
            }
        for (int c = 0; c < n; ++c)
            sym_p_[static_cast<std::size_t>(c) + 1] += sym_p_[static_cast<std::size_t>(c)];
        sym_row_.resize(static_cast<std::size_t>(sym_p_[static_cast<std::size_t>(n)]));
        sym_entry_.resize(sym_row_.size());
        std::vector<int> at(sym_p_.begin(), sym_p_.end() - 1);
        const auto put = [&](int col, int row, int q) {
            const auto k = static_cast<std::size_t>(at[static_cast<std::size_t>(col)]++);
            sym_row_[k] = row;
            sym_entry_[k] = q;
        };
        for (int j = 0; j < n; ++j)
            for (int q = bp_[static_cast<std::size_t>(j)]; q < bp_[static_cast<std::size_t>(j) + 1];
                 ++q) {
                const int i = bi_[static_cast<std::size_t>(q)];
                put(j, i, q);
                if (i != j) put(i, j, q);
            }
        in_factor_.assign(static_cast<std::size_t>(n), 0);
        // 3. The symbolic factor of B in its own order (natural, not postordered again).
        b_ = header(n, bp_, bi_);
        common_.method[0].ordering = CHOLMOD_NATURAL;
        common_.postorder = 0;
        l_ = cholmod_analyze(&b_, &common_);
        if (!l_) throw std::runtime_error("CHOLMOD analysis failed");
        rhs_.resize(static_cast<std::size_t>(n));
    }
    // Factors the matrix whose pattern entry s (in column c) has the value value(s, c), read in
    // the factor's own order (no matrix in the pattern's order is built). Returns false if the
    // factor is not usable: D not safely positive.
    // `free_rows` (per row of the pattern, in the caller's order): which rows are not identity
    // rows, so that update() knows what the factor holds.
    template <class Value>
    bool factor(Value&& value, const std::vector<std::uint8_t>& free_rows) {
        for (std::size_t k = 0; k < in_factor_.size(); ++k)
            in_factor_[k] = free_rows[static_cast<std::size_t>(perm_[k])];
        for (std::size_t q = 0; q < bx_.size(); ++q) bx_[q] = value(source_[q], source_col_[q]);
        b_.x = bx_.data();
        b_.xtype = CHOLMOD_REAL;
        const int ok = cholmod_factorize(&b_, l_, &common_);
        b_.xtype = CHOLMOD_PATTERN;
        if (!ok || common_.status != CHOLMOD_OK || l_->is_ll) return false;
        return d_safely_positive();
    }
    // Turns the factor into that of the matrix with the free rows `free_rows` (the values as in
    // factor()): rows leaving are deleted (they become identity rows, cholmod_rowdel), rows
    // joining are added (cholmod_rowadd) in ascending order, each with its entries to the rows
    // the factor holds at that moment. The result depends only on the factor it starts from and
    // the two sets: deterministic. Returns false (the caller factors afresh) if more than
    // `max_changes` rows change or D is not safely positive afterwards.
    template <class Value>
    bool update(Value&& value, const std::vector<std::uint8_t>& free_rows,
                std::size_t max_changes) {
        const std::size_t n = in_factor_.size();
        std::size_t changes = 0;
        for (std::size_t k = 0; k < n && changes <= max_changes; ++k)
            changes += in_factor_[k] != free_rows[static_cast<std::size_t>(perm_[k])];
        if (changes > max_changes) return false;
        for (std::size_t k = 0; k < n; ++k)
            if (in_factor_[k] && !free_rows[static_cast<std::size_t>(perm_[k])]) {
                if (!cholmod_rowdel(k, nullptr, l_, &common_)) return false;
                in_factor_[k] = 0;
            }
        for (std::size_t k = 0; k < n; ++k) {
            if (in_factor_[k] || !free_rows[static_cast<std::size_t>(perm_[k])]) continue;
            r_row_.clear();
            r_val_.clear();
            for (int q = sym_p_[k]; q < sym_p_[k + 1]; ++q) {
                const auto i = static_cast<std::size_t>(sym_row_[static_cast<std::size_t>(q)]);
                if (i != k && !in_factor_[i]) continue;
                const auto e = static_cast<std::size_t>(sym_entry_[static_cast<std::size_t>(q)]);
                r_row_.push_back(static_cast<int>(i));
                r_val_.push_back(value(source_[e], source_col_[e]));
            }
            int rp[2] = {0, static_cast<int>(r_row_.size())};
            cholmod_sparse r{};
            r.nrow = n;
            r.ncol = 1;
            r.nzmax = r_row_.size();
            r.p = rp;
            r.i = r_row_.data();
            r.x = r_val_.data();
            r.stype = 0;
            r.itype = CHOLMOD_INT;
            r.xtype = CHOLMOD_REAL;
            r.dtype = CHOLMOD_DOUBLE;
            r.sorted = 1;
            r.packed = 1;
            if (!cholmod_rowadd(k, &r, l_, &common_)) return false;
            in_factor_[k] = 1;
        }
        return d_safely_positive();
    }

  private:
    bool d_safely_positive() const {
        const auto* lp = static_cast<const int*>(l_->p);
        const auto* lx = static_cast<const double*>(l_->x);
        double dmin = std::numeric_limits<double>::infinity(), dmax = 0.0;
        for (int j = 0; j < n_; ++j) {
            const double d = lx[lp[j]];  // simplicial LDL': D(j,j) leads column j
            dmin = std::min(dmin, d);
            dmax = std::max(dmax, d);
        }
        return dmin > 1e-13 * dmax;
    }

  public:
    void solve(std::vector<double>& b) {
        for (int k = 0; k < n_; ++k)
            rhs_[static_cast<std::size_t>(k)] =
                b[static_cast<std::size_t>(perm_[static_cast<std::size_t>(k)])];
        cholmod_dense rhs{};
        rhs.nrow = static_cast<std::size_t>(n_);
        rhs.ncol = 1;
        rhs.nzmax = rhs.d = static_cast<std::size_t>(n_);
        rhs.x = rhs_.data();
        rhs.xtype = CHOLMOD_REAL;
        rhs.dtype = CHOLMOD_DOUBLE;
        if (!cholmod_solve2(CHOLMOD_A, l_, &rhs, nullptr, &x_, nullptr, &y_, &e_, &common_))
            throw std::runtime_error("CHOLMOD solve failed (out of memory)");
        const auto* x = static_cast<const double*>(x_->x);
        for (int k = 0; k < n_; ++k)
            b[static_cast<std::size_t>(perm_[static_cast<std::size_t>(k)])] = x[k];
    }

  private:
    static cholmod_sparse header(int n, const std::vector<int>& p, const std::vector<int>& i) {
        cholmod_sparse a{};
        a.nrow = a.ncol = static_cast<std::size_t>(n);
        a.nzmax = i.size();
        a.p = const_cast<int*>(p.data());  // CHOLMOD reads the pattern, never writes it
        a.i = const_cast<int*>(i.data());
        a.stype = 1;  // the upper triangle is read
        a.itype = CHOLMOD_INT;
        a.xtype = CHOLMOD_PATTERN;
        a.dtype = CHOLMOD_DOUBLE;
        a.sorted = 1;
        a.packed = 1;
        return a;
    }
    void release() {
        for (cholmod_dense** d : {&x_, &y_, &e_})
            if (*d) cholmod_free_dense(d, &common_);
        if (l_) cholmod_free_factor(&l_, &common_);
    }
    cholmod_common common_{};
    cholmod_sparse b_{};
    cholmod_factor* l_ = nullptr;
    cholmod_dense *x_ = nullptr, *y_ = nullptr, *e_ = nullptr;
    int n_ = 0;
    std::vector<int> perm_, bp_, bi_, source_, source_col_;
    std::vector<int> sym_p_, sym_row_, sym_entry_;  // both triangles of B, by column
    std::vector<std::uint8_t> in_factor_;           // per row of B: not an identity row
    std::vector<int> r_row_;                        // update(): the column being added
    std::vector<double> r_val_;
    std::vector<double> bx_, rhs_;
};

}  // namespace lsm
