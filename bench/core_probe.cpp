// What the second core costs right now: the round trip of one cache line between two threads,
// and the fork-join and barrier costs of an OpenMP team of two. On a shared virtual machine
// these change from minute to minute (docs/PERFORMANCE.md, "Tenth round": the round trip was
// 132-181 ns in the regime where two threads paid and 361-448 ns where they did not), so
// bench/thread_scaling.py runs this after each timed run to say which regime the run saw.
//
//     build/bench/core_probe        one JSON line: round_trip_ns, omp_region_ns, omp_barrier_ns
#include <omp.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <thread>

namespace {

using Clock = std::chrono::steady_clock;

double nanoseconds_per(Clock::time_point t0, Clock::time_point t1, std::int64_t n) {
    return std::chrono::duration<double, std::nano>(t1 - t0).count() / static_cast<double>(n);
}

// One counter, written in turn by two threads: each write must travel to the other core
// and its answer back before the next, so the time per exchange is the round trip.
double cache_line_round_trip_ns(std::int64_t exchanges) {
    alignas(64) std::atomic<std::int64_t> turn{0};
    std::thread answerer([&] {
        for (std::int64_t k = 0; k < exchanges; ++k) {
            while (turn.load(std::memory_order_acquire) != 2 * k + 1) {
            }
            turn.store(2 * k + 2, std::memory_order_release);
        }
    });
    const auto t0 = Clock::now();
    for (std::int64_t k = 0; k < exchanges; ++k) {
        turn.store(2 * k + 1, std::memory_order_release);
        while (turn.load(std::memory_order_acquire) != 2 * k + 2) {
        }
    }
    const auto t1 = Clock::now();
    answerer.join();
    return nanoseconds_per(t0, t1, exchanges);
}

}  // namespace

int main() {
    constexpr std::int64_t kExchanges = 200000;
    constexpr std::int64_t kRegions = 100000;
    const double round_trip = cache_line_round_trip_ns(kExchanges);

    // Each region's work: one increment of a shared counter by each thread, so that the region
    // is not optimised away. It moves the counter's line between the cores once, so
    // omp_region_ns includes about one round trip on top of the fork-join itself.
    std::atomic<std::int64_t> work{0};
    const auto r0 = Clock::now();
    for (std::int64_t k = 0; k < kRegions; ++k) {
#pragma omp parallel num_threads(2)
        work.fetch_add(1, std::memory_order_relaxed);
    }
    const auto r1 = Clock::now();
#pragma omp parallel num_threads(2)
    for (std::int64_t k = 0; k < kRegions; ++k) {
#pragma omp barrier
    }
    const auto r2 = Clock::now();
    std::printf(
        "{\"round_trip_ns\": %.1f, \"omp_region_ns\": %.1f, \"omp_barrier_ns\": %.1f, "
        "\"regions\": %lld}\n",
        round_trip, nanoseconds_per(r0, r1, kRegions), nanoseconds_per(r1, r2, kRegions),
        static_cast<long long>(work.load() / 2));
    return 0;
}
