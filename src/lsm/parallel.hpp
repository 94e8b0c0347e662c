// The step's parallel loops: one SIMD loop, across the OpenMP threads when it is long enough,
// and a sum whose bits do not depend on the thread count.
#pragma once

#include <omp.h>

#include <algorithm>
#include <cstdint>
#include <limits>

#include "lsm/workspace.hpp"

namespace lsm {

// Loops over fewer items than parallel_min_items() run on one thread, and the friction solve's
// component passes over fewer pairs than parallel_min_pairs(). At the flat fault's 4,096
// particles a loop takes one to a few microseconds, about what an OpenMP fork-join costs on a
// quiet machine, and far less than it costs when the other core is busy (a region then waits
// for a descheduled thread). Results are the same bits whatever the thresholds and the thread
// count, so they are a matter of speed alone: measured values in docs/PERFORMANCE.md
// ("Threads"), settable for such measurements (lsm-runner --parallel-min-items/-pairs).
struct ParallelThresholds {
    // Particles or bonds per loop: the flat fault's 4,096 particles run slower on 2 threads
    // (fork-joins of microsecond loops), the 128 x 128 gouge's 16,384 faster.
    std::int32_t items = 8192;
    // Touching pairs per friction pass (the gouge's ~5,000 pairs per solve pay on 2 threads).
    std::int64_t pairs = 1024;
};
// The calling thread's: the thresholds are read where a loop decides whether to fork, on the
// thread that steps the Simulation, so two runs stepped on two threads of one process (the
// Python module's lsm.run releases the GIL) each have their own and the runner's tuner
// (runner/thread_tuner.hpp) switches only its own run's.
inline ParallelThresholds& parallel_thresholds() {
    thread_local ParallelThresholds t;
    return t;
}
// With one thread no loop enters an OpenMP region: a region of one thread still calls into the
// runtime, and its loop is compiled apart from the caller (the states' pass of the friction
// solve ran ~3x slower in one; the contact list counted its pairs, then wrote them).
inline bool one_thread() {
    return omp_get_max_threads() == 1;
}
inline std::int32_t parallel_min_items() {
    return one_thread() ? std::numeric_limits<std::int32_t>::max() : parallel_thresholds().items;
}
inline std::int64_t parallel_min_pairs() {
    return one_thread() ? std::numeric_limits<std::int64_t>::max() : parallel_thresholds().pairs;
}

// body(i) for i in [0, n) as one SIMD loop, across the threads when n is large enough. Below
// the threshold no OpenMP region is entered at all (an `if` clause would still call into the
// runtime for a team of one). body must not depend on the order of the iterations.
template <class Body>
inline void parallel_simd_for(std::int32_t n, Body&& body) {
    if (n >= parallel_min_items()) {
        // Each thread its own copy of the body, for the same reason as below: through the
        // shared body's address its captures would be reloaded every iteration.
#pragma omp parallel
        {
            auto local = body;
#pragma omp for simd schedule(static)
            for (std::int32_t i = 0; i < n; ++i) local(i);
        }
    } else {
        // A copy the parallel branch never sees: that branch takes the body's address, after
        // which g++ 12 must assume the loop's stores may change what the body captured, reloads
        // it every iteration and leaves the loop scalar (measured: the viscous-work loop, ~10 %
        // of a flat-fault step).
        auto local = body;
#pragma omp simd
        for (std::int32_t i = 0; i < n; ++i) local(i);
    }
}

// body(i) for i in [0, n) in contiguous stretches across the threads when n >= min_items
// (parallel_min_pairs() for the friction solve's passes over pairs), else on this thread, a
// SIMD loop either way. For loops whose iterations are independent: each writes only its own
// items.
template <class Body>
inline void parallel_for_if(std::int64_t n, std::int64_t min_items, Body&& body) {
    if (n >= min_items) {
#pragma omp parallel
        {
            auto local = body;  // (as in parallel_simd_for)
#pragma omp for simd schedule(static)
            for (std::int64_t i = 0; i < n; ++i) local(i);
        }
    } else {
        auto local = body;  // (as in parallel_simd_for: else the loop reloads the captures)
#pragma omp simd
        for (std::int64_t i = 0; i < n; ++i) local(i);
    }
}

// Sum of value(p) over p in [0, n) in fixed blocks of kSumBlock, each summed in eight
// interleaved accumulators: a fixed summation order (the same bits for any thread count)
// without one long dependency chain. `value` is computed where it is summed (no array
// written and read back); it must be a pure function of p.
inline constexpr std::int32_t kSumBlock = 1024;
template <class Value>
double deterministic_sum_of(Workspace& ws, std::int32_t n, Value value);
double deterministic_sum(Workspace& ws, std::int32_t n, const double* values);

// The same sum, and with it the largest of top(p) >= 0 over p (0 for n = 0; a NaN of top is
// passed over, as std::max passes it over), in one pass: each block's sum as above and its
// maximum in eight lanes of its own. Max is exact in any order, so the maximum is the same
// whatever the blocks and lanes; the sum is deterministic_sum_of's, bit for bit.
struct SumAndMax {
    double sum = 0.0;
    double max = 0.0;
};
template <class Value, class Top>
SumAndMax deterministic_sum_and_max_of(Workspace& ws, std::int32_t n, Value value, Top top);

namespace detail {
// Block b of deterministic_sum_of (its partial sum) and, WithMax, of its maximum. The half kick
// sums the viscous work in these same lanes and pairwise order in its own loop
// (kick_viscous_block, stepper.cpp), and book_viscous_work() mixes its blocks with these: a
// change of the order here must be made there too.
template <bool WithMax, class Value, class Top>
inline void sum_block(std::int32_t b, std::int32_t n, Value& value, Top& top, double* partial,
                      double* partial_max) {
    double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    double hi[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    const std::int32_t begin = b * kSumBlock, end = std::min(n, (b + 1) * kSumBlock);
    std::int32_t p = begin;
    if constexpr (WithMax) {
        // The eight lanes as one vector (each its own accumulator: the bits of the scalar
        // loop). Without it g++ 12 left the sum and max of |v|^2 scalar; with it a sum of a
        // gather (E_p's, when it was in bond order) built its vectors through the stack, slower
        // than scalar.
        for (; p + 8 <= end; p += 8) {
#pragma omp simd
            for (int l = 0; l < 8; ++l) {
                acc[l] += value(p + l);
                hi[l] = std::max(hi[l], top(p + l));
            }
        }
    } else {
        for (; p + 8 <= end; p += 8)
            for (int l = 0; l < 8; ++l) acc[l] += value(p + l);
    }
    for (int l = 0; p < end; ++p, ++l) {
        acc[l] += value(p);
        if constexpr (WithMax) hi[l] = std::max(hi[l], top(p));
    }
    partial[b] = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
    if constexpr (WithMax)
        partial_max[b] = std::max(std::max(std::max(hi[0], hi[1]), std::max(hi[2], hi[3])),
                                  std::max(std::max(hi[4], hi[5]), std::max(hi[6], hi[7])));
}
template <bool WithMax, class Value, class Top>
inline SumAndMax sum_blocks(Workspace& ws, std::int32_t n, Value value, Top top) {
    const std::int32_t nblocks = (n + kSumBlock - 1) / kSumBlock;
    ws.partial.resize(static_cast<std::size_t>(nblocks));
    if constexpr (WithMax) ws.partial_max.resize(static_cast<std::size_t>(nblocks));
    double* partial = ws.partial.data();
    double* partial_max = WithMax ? ws.partial_max.data() : nullptr;
    if (n >= parallel_min_items()) {
#pragma omp parallel for schedule(static)
        for (std::int32_t b = 0; b < nblocks; ++b)
            sum_block<WithMax>(b, n, value, top, partial, partial_max);
    } else {
        for (std::int32_t b = 0; b < nblocks; ++b)
            sum_block<WithMax>(b, n, value, top, partial, partial_max);
    }
    SumAndMax r;
    for (std::int32_t b = 0; b < nblocks; ++b) r.sum += partial[b];
    if constexpr (WithMax)
        for (std::int32_t b = 0; b < nblocks; ++b) r.max = std::max(r.max, partial_max[b]);
    return r;
}
}  // namespace detail

template <class Value>
double deterministic_sum_of(Workspace& ws, std::int32_t n, Value value) {
    const auto none = [](std::int32_t) { return 0.0; };
    return detail::sum_blocks<false>(ws, n, value, none).sum;
}
template <class Value, class Top>
SumAndMax deterministic_sum_and_max_of(Workspace& ws, std::int32_t n, Value value, Top top) {
    return detail::sum_blocks<true>(ws, n, value, top);
}

// Largest of values[p] >= 0 over p in [0, n) (0 for n = 0), in eight lanes (vectorised; a max
// is exact, so the result does not depend on the order).
double max_of(std::int32_t n, const double* values);

}  // namespace lsm
