// How long each thread works in each OpenMP region of a run, and how long the main thread
// waits at the region's end for the others: a library loaded before libgomp that wraps
// GOMP_parallel (the entry of every `#pragma omp parallel` that GCC compiles).
//
//     LD_PRELOAD=build/bench/libregion_balance.so OMP_NUM_THREADS=2 build/lsm-runner ...
//
// At exit it writes one JSON document (to the file named by REGION_BALANCE_OUT, else to
// standard error): per region (its outlined function's address within its object, for
// `addr2line -f -C -e build/lsm-runner ADDRESS`), the calls, the region's wall seconds, each
// thread's seconds from the region's start to the end of its work, and the main thread's wait
// (wall minus its own). docs/PERFORMANCE.md, "Twelfth round", found the 256 x 256 flat
// fault's bond pass split unevenly with it. Regions are expected to be started from one thread
// (the runner's); the first 255 distinct regions are kept apart, the rest pooled.
#include <dlfcn.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

extern "C" int omp_get_thread_num();

namespace {

using Clock = std::chrono::steady_clock;
using Parallel = void (*)(void (*)(void*), void*, unsigned, unsigned);

constexpr int kRegions = 256;  // the last slot pools everything past the first 255
constexpr int kThreads = 8;    // threads whose work is timed apart (the rest are not)

struct Region {
    const void* fn = nullptr;
    std::int64_t calls = 0;
    double wall = 0.0;
    double work[kThreads] = {};
};
Region regions[kRegions];
int used = 0;

struct Call {
    void (*fn)(void*);
    void* data;
    Clock::time_point start;
    Region* region;
};

double seconds(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double>(b - a).count();
}

// Each thread of the team: the region's own body, then its time since the region began.
void timed_body(void* p) {
    auto* call = static_cast<Call*>(p);
    call->fn(call->data);
    const int t = omp_get_thread_num();
    if (t >= 0 && t < kThreads) call->region->work[t] += seconds(call->start, Clock::now());
}

Region* region_of(const void* fn) {
    for (int k = 0; k < used; ++k)
        if (regions[k].fn == fn) return &regions[k];
    if (used < kRegions - 1) {
        regions[used].fn = fn;
        return &regions[used++];
    }
    return &regions[kRegions - 1];
}

struct Report {
    ~Report() {
        const char* path = std::getenv("REGION_BALANCE_OUT");
        std::FILE* out = path ? std::fopen(path, "w") : stderr;
        if (!out) return;
        double wall = 0.0, wait = 0.0;
        bool first = true;
        const auto emit = [&](const Region& r) {
            Dl_info info{};
            std::uintptr_t offset = 0;
            const char* object = "";
            if (r.fn && dladdr(r.fn, &info) && info.dli_fbase) {
                offset = reinterpret_cast<std::uintptr_t>(r.fn) -
                         reinterpret_cast<std::uintptr_t>(info.dli_fbase);
                object = info.dli_fname ? info.dli_fname : "";
            }
            std::fprintf(out,
                         "%s\n  {\"address\": \"0x%llx\", \"object\": \"%s\", \"calls\": %lld, "
                         "\"wall_s\": %.6f, \"main_wait_s\": %.6f, \"thread_s\": [",
                         first ? "" : ",", static_cast<unsigned long long>(offset), object,
                         static_cast<long long>(r.calls), r.wall, r.wall - r.work[0]);
            for (int t = 0; t < kThreads; ++t)
                std::fprintf(out, "%s%.6f", t ? ", " : "", r.work[t]);
            std::fprintf(out, "]}");
            first = false;
            wall += r.wall;
            wait += r.wall - r.work[0];
        };
        std::fprintf(out, "{\"regions\": [");
        for (int k = 0; k < used; ++k) emit(regions[k]);
        if (regions[kRegions - 1].calls > 0) emit(regions[kRegions - 1]);  // the pooled rest
        std::fprintf(out, "\n], \"wall_s\": %.6f, \"main_wait_s\": %.6f}\n", wall, wait);
        if (out != stderr) std::fclose(out);
    }
} report;

}  // namespace

extern "C" void GOMP_parallel(void (*fn)(void*), void* data, unsigned threads, unsigned flags) {
    static const auto real = reinterpret_cast<Parallel>(dlsym(RTLD_NEXT, "GOMP_parallel"));
    if (!real) std::abort();  // (loaded without libgomp after it: nothing to wrap)
    Call call{fn, data, Clock::now(), region_of(reinterpret_cast<const void*>(fn))};
    real(timed_body, &call, threads, flags);
    call.region->wall += seconds(call.start, Clock::now());
    ++call.region->calls;
}
