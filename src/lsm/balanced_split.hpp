// Where each thread's stretch of a parallel pass begins: in proportion to how fast each thread
// went through its stretches of the passes before, so that the threads end together.
//
// Why: a static split into equal stretches leaves one thread waiting at the region's end when
// the items differ in cost from one part of the range to another, or the cores in speed. The
// 256 x 256 flat fault's bond pass was both: in the layout sorted by rank alone its first half
// held the lattice rows' bonds (both particles in one stream of x and z), its second the
// diagonal ones (two streams), and on 2 threads the second thread took 1.2-1.5x the first's
// time, the first waiting at the barrier (docs/PERFORMANCE.md, "Twelfth round"). The layout is
// now in stripes of particles (workspace.hpp), each stripe holding both kinds, so that cause is
// mostly gone; a virtual machine's two vCPUs may still run at different speeds for minutes at a
// time (equal stretches were not measurably faster: "Thirteenth round").
//
// Only where a stretch begins depends on the timing. Each item's value is computed by itself
// (the pass's contract), so the results are the same bits for any split; the split lives in
// the Workspace, never in the State, and a resumed run equals an uninterrupted one.
#pragma once

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>

namespace lsm {

class BalancedSplit {
  public:
    // Weight of the latest pass in the shares (an exponential mean over ~4 passes: a preempted
    // thread's one slow pass moves its share by a quarter of the error at most).
    static constexpr double kSmoothing = 0.25;
    // No thread's share falls below this fraction of an equal one (a thread stalled for a
    // whole pass is not starved of work afterwards).
    static constexpr double kMinFraction = 0.25;

    // On the calling thread, before the region: the shares for nt threads (equal ones if the
    // last passes had another thread count).
    void prepare(int nt) {
        const auto unt = static_cast<std::size_t>(std::max(nt, 1));
        if (share_.size() == unt) return;
        share_.assign(unt, 1.0 / static_cast<double>(unt));
        items_.assign(unt, 0);
        seconds_.assign(unt, 0.0);
    }
    // Inside the region, read only: thread t of nt takes [bound(t), bound(t + 1)) of [0, n).
    // bound(0) = 0 and bound(nt) = n; equal stretches if nt is not what prepare() was told.
    std::int64_t bound(int t, int nt, std::int64_t n) const {
        if (t <= 0) return 0;
        if (t >= nt) return n;
        if (share_.size() != static_cast<std::size_t>(nt))
            return n * static_cast<std::int64_t>(t) / static_cast<std::int64_t>(nt);
        double before = 0.0;
        for (int k = 0; k < t; ++k) before += share_[static_cast<std::size_t>(k)];
        const auto b = static_cast<std::int64_t>(before * static_cast<double>(n));
        return std::clamp<std::int64_t>(b, 0, n);
    }
    // Inside the region: thread t went through `items` of the range in `seconds`. (Each thread
    // writes its own slot.)
    void record(int t, std::int64_t items, double seconds) {
        const auto ut = static_cast<std::size_t>(t);
        if (ut >= items_.size()) return;
        items_[ut] = items;
        seconds_[ut] = seconds;
    }
    // On the calling thread, after the region: the next shares, moved toward each thread's
    // items per second over the sum of them. A pass in which some thread recorded no time or
    // no items changes nothing.
    void update() {
        const std::size_t nt = share_.size();
        if (nt < 2) return;
        double total_speed = 0.0;
        for (std::size_t t = 0; t < nt; ++t) {
            if (!(seconds_[t] > 0.0) || items_[t] <= 0) return;
            total_speed += static_cast<double>(items_[t]) / seconds_[t];
        }
        // A mean of two sets of fractions that each sum to 1; then those below the floor are
        // raised to it, and what that takes comes from the others in proportion to what they
        // hold above it (nt floors are a quarter of the range: always possible).
        const double floor = kMinFraction / static_cast<double>(nt);
        double deficit = 0.0, above = 0.0;
        for (std::size_t t = 0; t < nt; ++t) {
            const double target = static_cast<double>(items_[t]) / seconds_[t] / total_speed;
            share_[t] = (1.0 - kSmoothing) * share_[t] + kSmoothing * target;
            if (share_[t] < floor)
                deficit += floor - share_[t];
            else
                above += share_[t] - floor;
        }
        for (std::size_t t = 0; t < nt; ++t) {
            if (share_[t] < floor)
                share_[t] = floor;
            else if (deficit > 0.0)
                share_[t] -= deficit * (share_[t] - floor) / above;
        }
        for (std::size_t t = 0; t < nt; ++t) {
            items_[t] = 0;
            seconds_[t] = 0.0;
        }
    }
    // Thread t's share of the range (the tests; 0 before prepare()).
    double share(int t) const {
        const auto ut = static_cast<std::size_t>(t);
        return ut < share_.size() ? share_[ut] : 0.0;
    }

  private:
    std::vector<double> share_;  // per thread: its fraction of the range (sum 1)
    std::vector<std::int64_t> items_;
    std::vector<double> seconds_;
};

// body(lo, hi) over [0, n) split between the threads by `split`: each thread's time from the
// region's start to the end of its stretch is recorded (so that a thread that starts late takes
// less: the fixed point of BalancedSplit::update() is the threads ending together), and the
// shares are updated after the region. Call only where a region is wanted (n at or above the
// pass's threshold). `snap(b)` moves a boundary b of [0, n) to where a stretch may begin (a
// pass over runs begins at a run's first item): nondecreasing, snap(0) = 0, snap(n) = n.
// body returns a count; the counts' sum is returned (an integer sum: any split, the same).
template <class Snap, class Body>
std::int64_t balanced_parallel(BalancedSplit& split, std::int64_t n, Snap&& snap, Body&& body) {
    split.prepare(omp_get_max_threads());
    const auto start = std::chrono::steady_clock::now();
    std::int64_t count = 0;
#pragma omp parallel reduction(+ : count)
    {
        const int nt = omp_get_num_threads();
        const int t = omp_get_thread_num();
        const std::int64_t lo = snap(split.bound(t, nt, n));
        const std::int64_t hi = snap(split.bound(t + 1, nt, n));
        count += body(lo, hi);
        split.record(
            t, hi - lo,
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
    split.update();
    return count;
}

}  // namespace lsm
