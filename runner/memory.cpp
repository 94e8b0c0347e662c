#include "memory.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <cstdio>
#include <limits>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>

#include "files.hpp"
#include "series.hpp"

namespace lsm::io {

namespace {

// The memory this process may use, in bytes, and what sets it: the address-space limit
// (ulimit -v), the cgroup's memory.max (v2), and the machine's available memory plus free swap.
std::pair<double, std::string> memory_available() {
    std::pair<double, std::string> best{std::numeric_limits<double>::infinity(), ""};
    auto consider = [&](double bytes, const std::string& what) {
        if (bytes > 0 && bytes < best.first) best = {bytes, what};
    };
    struct rlimit rl {};
    if (::getrlimit(RLIMIT_AS, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY)
        consider(static_cast<double>(rl.rlim_cur), "the address-space limit (ulimit -v)");
    try {
        std::istringstream cg(read_regular_file("/proc/self/cgroup", 1 << 16));
        std::string line;
        while (std::getline(cg, line))
            if (line.rfind("0::", 0) == 0) {
                const std::string dir = "/sys/fs/cgroup" + line.substr(3);
                const std::string max = read_regular_file(dir + "/memory.max", 256);
                if (max.rfind("max", 0) != 0) {
                    double used = 0.0;
                    try {
                        used = std::stod(read_regular_file(dir + "/memory.current", 256));
                    } catch (const std::exception&) {
                    }
                    consider(std::stod(max) - used, "the cgroup's memory.max");
                }
            }
    } catch (const std::exception&) {  // no cgroup v2 here: that limit does not apply
    }
    try {
        std::istringstream mi(read_regular_file("/proc/meminfo", 1 << 20));
        std::string key;
        double kb = 0.0, avail = -1.0, swap = 0.0;
        std::string unit;
        while (mi >> key >> kb) {
            std::getline(mi, unit);
            if (key == "MemAvailable:") avail = kb * 1024.0;
            if (key == "SwapFree:") swap = kb * 1024.0;
        }
        if (avail >= 0) consider(avail + swap, "the machine's available memory and free swap");
    } catch (const std::exception&) {
    }
    return best;
}

}  // namespace

// Refuses, before anything is built, a run that cannot fit: the largest allowed lattice
// (16.8 M particles) ran 66 s under a memory limit before it failed. Measured peak resident
// size (docs/RELIABILITY.md): 20 MB + 630 bytes per particle (flat fault and gouge, 65 k to
// 524 k particles), so this estimate refuses only runs that would not fit. The time series
// adds 8 bytes per column and sample, held about three times at a checkpoint (the growing
// vectors' spare capacity, and the file image).
MemoryEstimate estimate_memory(const LoadedScenario& sc) {
    const auto& g = sc.params.geometry;
    MemoryEstimate e;
    e.particles = static_cast<double>(g.nx) * (2.0 * g.block_rows + g.gouge.rows);
    // At most one sample per step: a sample interval below the smallest step samples every step.
    const TimeParams& t = sc.params.time;
    const double smallest_step = t.policy == DtPolicy::adaptive ? t.adaptive.dt_min : t.dt;
    e.samples = sc.run.duration / std::max(sc.run.output.sample_interval, smallest_step);
    e.series_bytes = 24.0 * static_cast<double>(Series::columns().size()) * e.samples;
    e.need_bytes = 20e6 + 630.0 * e.particles + e.series_bytes;
    std::tie(e.available_bytes, e.limited_by) = memory_available();
    return e;
}

void check_memory(const LoadedScenario& sc) {
    const MemoryEstimate e = estimate_memory(sc);
    if (e.need_bytes > e.available_bytes) {
        char msg[320];
        std::snprintf(msg, sizeof msg,
                      "the run needs about %.2f GB of memory (%.0f particles, %.3g time-series "
                      "samples); %s allows %.2f GB",
                      e.need_bytes / 1e9, e.particles, e.samples, e.limited_by.c_str(),
                      e.available_bytes / 1e9);
        throw scenario_error_at(
            sc, e.series_bytes > 630.0 * e.particles ? "output.sample_interval" : "geometry", msg);
    }
}

}  // namespace lsm::io
