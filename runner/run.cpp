#include "run.hpp"

#include <fcntl.h>
#include <omp.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <vector>

#include "checkpoint.hpp"
#include "events.hpp"
#include "files.hpp"
#include "lsm/digest.hpp"
#include "lsm/stepper.hpp"
#include "schema.hpp"
#include "snapshots.hpp"
#include "step_limit.hpp"
#include "summary.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

// Checkpoint files are named by step so that lexical order is chronological.
std::string checkpoint_name(std::int64_t step) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "ckpt_%012lld.h5", static_cast<long long>(step));
    return buf;
}

std::vector<fs::path> list_checkpoints(const fs::path& dir) {
    std::vector<fs::path> v;
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) return v;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        if (n.rfind("ckpt_", 0) == 0 && n.size() == 5 + 12 + 3 && n.substr(n.size() - 3) == ".h5")
            v.push_back(e.path());
    }
    std::sort(v.begin(), v.end());
    return v;
}

// Fields of the resolved scenario that must agree between a checkpoint and the scenario that
// resumes it: all but those the schema marks x-resume-safe.
std::vector<std::string> unsafe_differences(const nlohmann::json& a, const nlohmann::json& b) {
    const nlohmann::json schema = scenario_schema();
    std::vector<std::string> diff;
    for (const std::string& path : schema_leaf_paths(schema)) {
        const nlohmann::json* s = schema_at(schema, path);
        if (s && s->value("x-resume-safe", false)) continue;
        std::string pointer;
        for (const std::string& key : split_key_path(path)) {
            pointer.push_back('/');
            pointer.append(key);
        }
        const nlohmann::json::json_pointer ptr(pointer);
        // A key one document lacks (a checkpoint written before the key existed) counts as
        // its schema default: that is the value the older program ran with.
        if (!a.contains(ptr) && !b.contains(ptr)) continue;
        const nlohmann::json none;
        const nlohmann::json& dflt = s && s->contains("default") ? s->at("default") : none;
        const nlohmann::json& va = a.contains(ptr) ? a.at(ptr) : dflt;
        const nlohmann::json& vb = b.contains(ptr) ? b.at(ptr) : dflt;
        if (va.is_null() || vb.is_null() || va != vb) diff.push_back(path);
    }
    return diff;
}

// Exclusive lock on the output directory for the life of the run: a second runner pointed
// at the same directory refuses instead of interleaving files.
struct DirLock {
    int fd = -1;
    explicit DirLock(const fs::path& dir) {
        const fs::path p = dir / ".lsm-runner.lock";
        // Never through a link planted at the name (it could create a file anywhere).
        fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC, 0644);
        if (fd < 0)
            throw OutputError("cannot create lock file " + p.string() + ": " +
                              (errno == ELOOP ? std::string("it is a symbolic link")
                                              : std::string(std::strerror(errno))));
        struct stat st {};
        if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
            ::close(fd);
            throw OutputError("lock file " + p.string() + " is not a regular file");
        }
        if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
            ::close(fd);
            throw OutputError("another lsm-runner is using " + dir.string());
        }
    }
    ~DirLock() {
        if (fd >= 0) ::close(fd);
    }
    DirLock(const DirLock&) = delete;
    DirLock& operator=(const DirLock&) = delete;
};

// A directory the run writes into: created if missing; refused if the name is taken by
// anything else, a symbolic link included (it would lead the outputs out of the run's directory).
void make_real_directory(const fs::path& dir) {
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(dir, ec);
    if (st.type() == fs::file_type::not_found) {
        fs::create_directory(dir, ec);
        if (ec) throw OutputError("cannot create " + dir.string() + ": " + ec.message());
    } else if (st.type() != fs::file_type::directory) {
        throw OutputError(dir.string() + " is not a directory (" +
                          (st.type() == fs::file_type::symlink ? "a symbolic link" : "a file") +
                          "): refusing to write through it");
    }
}

// Temporary files of writers that were killed (write_file_atomic names them <name>.tmp.<pid>).
// Called with the directory lock held, so no live writer owns one.
int remove_orphaned_temporaries(const fs::path& dir) {
    int removed = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string n = e.path().filename().string();
        const std::size_t at = n.rfind(".tmp.");
        if (at == std::string::npos || at == 0 || at + 5 == n.size()) continue;
        if (n.find_first_not_of("0123456789", at + 5) != std::string::npos) continue;
        const fs::file_status st = e.symlink_status(ec);
        if (ec || fs::is_directory(st)) continue;
        if (fs::remove(e.path(), ec)) ++removed;
    }
    return removed;
}

std::string joined(const std::vector<std::string>& v) {
    std::string list;
    for (const auto& d : v) {
        if (!list.empty()) list.append(", ");
        list.append(d);
    }
    return list;
}

// The one rule for a checkpoint written for another scenario (any field that may not change
// on resume differs): exit 2, whether the run resumes or starts afresh beside it.
void refuse_foreign_checkpoint(const LoadedScenario& sc, const fs::path& ckpt,
                               const nlohmann::json& resolved, const char* what) {
    const auto diff = unsafe_differences(resolved, sc.resolved);
    if (diff.empty()) return;
    throw ScenarioError(sc.source, 0, 0, diff.front(),
                        "checkpoint " + ckpt.string() + " belongs to another scenario (" +
                            joined(diff) + " differ; only fields marked resume-safe may): " + what);
}

void remove_checkpoint(const fs::path& ckpt) {
    std::error_code ec;
    fs::remove(ckpt, ec);
    fs::remove(checksum_path(ckpt.string()), ec);
}

// The summary of a completed run of exactly this scenario, if `summary_path` holds one.
bool summary_of(const std::string& summary_path, const std::string& scenario_sha256) {
    try {
        const auto j = nlohmann::json::parse(read_regular_file(summary_path, 64u << 20));
        return j.at("run").at("status") == "completed" &&
               j.at("scenario").at("sha256") == scenario_sha256;
    } catch (const std::exception&) {
        return false;
    }
}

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

// Refuses, before anything is built, a run that cannot fit: the largest allowed lattice
// (16.8 M particles) ran 66 s under a memory limit before it failed. Measured peak resident
// size (docs/RELIABILITY.md): 20 MB + 630 bytes per particle (flat fault and gouge, 65 k to
// 524 k particles), so this estimate refuses only runs that would not fit. The time series
// adds 8 bytes per column and sample, held about three times at a checkpoint (the growing
// vectors' spare capacity, and the file image).
void check_memory(const LoadedScenario& sc) {
    const auto& g = sc.params.geometry;
    const double particles = static_cast<double>(g.nx) * (2.0 * g.block_rows + g.gouge.rows);
    const double samples = sc.params.time.duration / sc.params.output.sample_interval;
    const double series = 24.0 * static_cast<double>(Series::columns().size()) * samples;
    const double need = 20e6 + 630.0 * particles + series;
    const auto [have, what] = memory_available();
    if (need > have) {
        char msg[320];
        std::snprintf(msg, sizeof msg,
                      "the run needs about %.2f GB of memory (%.0f particles, %.3g time-series "
                      "samples); %s allows %.2f GB",
                      need / 1e9, particles, samples, what.c_str(), have / 1e9);
        throw scenario_error_at(
            sc, series > 630.0 * particles ? "output.sample_interval" : "geometry", msg);
    }
}

}  // namespace

bool completed_run_of(const std::string& out_dir, const std::string& scenario_sha256) {
    return summary_of((fs::path(out_dir) / "summary.json").string(), scenario_sha256);
}

volatile std::sig_atomic_t g_stop_signal = 0;

nlohmann::json run_scenario(const LoadedScenario& sc, const RunOptions& opt) {
    const Params& p = sc.params;
    omp_set_num_threads(opt.threads);
    check_memory(sc);  // before anything is allocated or written
    // Built before anything is written: a step above the lattice's measured limit is refused
    // with nothing in the output directory (step_limit.hpp).
    Simulation sim(build_two_blocks(p));
    const StepLimitCheck step_limit = check_step_limit(sc, sim.model(), sim.state());

    std::error_code ec;
    fs::create_directories(opt.out_dir, ec);
    if (ec || !fs::is_directory(opt.out_dir))
        throw OutputError("cannot create output directory " + opt.out_dir + ": " +
                          (ec ? ec.message() : "exists and is not a directory"));
    if (::access(opt.out_dir.c_str(), W_OK) != 0)
        throw OutputError("output directory " + opt.out_dir + " is not writable");
    const fs::path out(opt.out_dir);
    DirLock lock(out);
    const std::string summary_path = (out / "summary.json").string();
    const fs::path ckdir = out / "checkpoints";
    make_real_directory(ckdir);
    const bool have_snapshots = fs::exists(fs::symlink_status(out / "snapshots"));
    if (have_snapshots) make_real_directory(out / "snapshots");
    // Writers killed mid-write (SIGKILL, power loss) leave <name>.tmp.<pid> files behind.
    int orphans = remove_orphaned_temporaries(out) + remove_orphaned_temporaries(ckdir);
    if (have_snapshots) orphans += remove_orphaned_temporaries(out / "snapshots");
    if (orphans > 0 && !opt.quiet)
        std::fprintf(stderr, "lsm-runner: removed %d temporary file(s) of an interrupted write\n",
                     orphans);

    if (opt.resume && completed_run_of(opt.out_dir, sc.sha256)) {
        // Resuming a run that finished with exactly this scenario: nothing to do, and the
        // summary of the run that did the work stays as it is.
        if (!opt.quiet)
            std::fprintf(stderr, "lsm-runner: %s is a completed run of this scenario\n",
                         summary_path.c_str());
        return nlohmann::json::parse(read_regular_file(summary_path, 64u << 20));
    }

    RunProgress prog;
    if (!opt.quiet)
        std::fprintf(stderr,
                     "lsm-runner: step limit 2/omega_max = %.6g under the normal load (%.6g "
                     "unloaded)\n",
                     step_limit.limit_loaded, step_limit.limit_initial);
    // A resumed run takes the warnings of its start from the checkpoint instead.
    for (const std::string& w : step_limit.warnings) {
        prog.warnings.push_back(w);
        if (!opt.quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", w.c_str());
    }
    if (p.friction.method == FrictionMethod::cundall) {
        // Eq. 38: the shear spring is stable only for dt/2 < 2 c sqrt(M / (2 K_s)).
        const double bound =
            2.0 * cundall_max_half_step(p.friction.cundall.ks, p.friction.cundall.c);
        if (p.time.dt > bound) {
            const std::string msg = "time.dt = " + std::to_string(p.time.dt) +
                                    " violates the Cundall stability bound (Eq. 38) dt < " +
                                    std::to_string(bound) +
                                    " for K_s = " + std::to_string(p.friction.cundall.ks) +
                                    ", c = " + std::to_string(p.friction.cundall.c);
            if (p.friction.cundall.enforce_dt_bound)
                throw scenario_error_at(sc, "time.dt",
                                        msg + " (friction.cundall.enforce_dt_bound is set)");
            prog.warnings.push_back(msg);
            if (!opt.quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", msg.c_str());
        }
    }

    const auto found = list_checkpoints(ckdir);
    if (opt.resume) {
        if (found.empty() && !opt.quiet)
            std::fprintf(stderr, "lsm-runner: no checkpoint in %s: starting a fresh run\n",
                         ckdir.c_str());
        bool loaded = found.empty();
        for (auto it = found.rbegin(); it != found.rend() && !loaded; ++it) {
            CheckpointData c;
            try {
                c = read_checkpoint(it->string());
            } catch (const CheckpointError& e) {
                std::fprintf(stderr,
                             "lsm-runner: checkpoint %s is unusable (%s); trying an older one\n",
                             it->c_str(), e.what());
                continue;
            }
            refuse_foreign_checkpoint(sc, *it, c.resolved, "nothing was changed");
            // Matching bytes, digests and scenario do not make the State this model's (a
            // program defect, or a file put together by hand): refused like a damaged file.
            if (const std::string why = state_mismatch(sim.model(), c.state); !why.empty()) {
                std::fprintf(stderr,
                             "lsm-runner: checkpoint %s is unusable (its State does not fit "
                             "the model: %s); trying an older one\n",
                             it->c_str(), why.c_str());
                continue;
            }
            sim.set_state(std::move(c.state));
            sim.restore_observables(c.observables);
            prog = std::move(c.progress);
            prog.resumes += 1;
            prog.resumed_from_step = sim.state().step;
            loaded = true;
            if (!opt.quiet)
                std::fprintf(stderr, "lsm-runner: resuming from %s (step %lld, t = %.6g)\n",
                             it->c_str(), static_cast<long long>(sim.state().step),
                             sim.state().time);
        }
        if (!loaded) throw OutputError("no usable checkpoint in " + ckdir.string());
    } else if (!found.empty()) {
        // A fresh run beside checkpoints: those of another scenario are never mixed with (nor
        // pruned as older than) this run's; those of an unfinished run of this scenario are
        // its only copy of that work. Only a finished run's are superseded.
        const bool finished = fs::exists(summary_path);
        for (auto it = found.rbegin(); it != found.rend(); ++it) {
            try {
                refuse_foreign_checkpoint(sc, *it, read_checkpoint(it->string()).resolved,
                                          "choose another --out, or remove them");
            } catch (const CheckpointError&) {
                continue;  // damaged: removed below with the rest
            }
            if (!finished)
                throw ScenarioError(sc.source, 0, 0, "",
                                    ckdir.string() +
                                        " holds checkpoints of an unfinished run of this "
                                        "scenario (newest " +
                                        it->filename().string() +
                                        "): continue it with --resume, or remove them to "
                                        "start afresh");
        }
        for (const auto& f : found) remove_checkpoint(f);
    }
    // A stale summary from an earlier run must not survive a run that fails; it is removed
    // only now that the run is going to step (a refused resume leaves it).
    fs::remove(summary_path, ec);

    auto checkpoint = [&] {
        const fs::path path = ckdir / checkpoint_name(sim.state().step);
        write_checkpoint(path.string(), sim.state(), sim.observables(), prog, sc.text, sc.resolved,
                         sc.sha256);
        auto all = list_checkpoints(ckdir);
        while (static_cast<int>(all.size()) > p.checkpoint.keep) {  // newest complete one kept
            remove_checkpoint(all.front());
            all.erase(all.begin());
        }
    };

    const double duration = p.time.duration;
    // Snapshots on their own cadence, after the step; numbered by the multiple of the
    // interval they stand for, so a resumed run continues the numbering.
    const double snap_dt = p.output.snapshot_interval;
    double next_snap = snap_dt > 0 ? std::ceil(sim.state().time / snap_dt) * snap_dt
                                   : std::numeric_limits<double>::infinity();
    if (sim.state().step > 0 && next_snap <= sim.state().time) next_snap += snap_dt;
    auto snapshot = [&] {
        char name[64];
        std::snprintf(name, sizeof name, "snap_%09lld.h5",
                      static_cast<long long>(std::llround(next_snap / snap_dt)));
        make_real_directory(out / "snapshots");
        write_snapshot((out / "snapshots" / name).string(), sim.model(), sim.state());
        write_xdmf_index(out.string());
        while (next_snap <= sim.state().time + 1e-6 * p.time.dt) next_snap += snap_dt;
    };
    if (snap_dt > 0 && sim.state().step == 0) snapshot();
    const double ck_dt = p.checkpoint.every_model_time;
    double next_ck_time = ck_dt > 0 ? (std::floor(sim.state().time / ck_dt) + 1.0) * ck_dt
                                    : std::numeric_limits<double>::infinity();
    const bool tty = !opt.quiet && ::isatty(STDERR_FILENO);
    const auto t0 = std::chrono::steady_clock::now();
    auto last_report = t0, last_ck_wall = t0;
    const std::int64_t step0 = sim.state().step;
    // Stop at the step boundary nearest the duration (the time is a sum of steps: round-off).
    // With the Eq. 38 check above and below, the step used is the one the State announces.
    while (sim.state().time + 0.5 * sim.state().dt.next < duration) {
        try {
            sim.step();
        } catch (const NumericalFailure& e) {  // say so if the step limit was warned about
            throw NumericalFailure(with_step_limit_warnings(e.what(), prog.warnings));
        }
        if (sim.observables().time + 1e-6 * p.time.dt >= prog.next_sample) {
            prog.series.append(sim);
            prog.next_sample += p.output.sample_interval;
        }
        // Cadences compare with a tolerance of 1e-6 dt: model time is a sum of steps.
        const double slack = 1e-6 * p.time.dt;
        if (sim.state().time + slack >= next_snap) snapshot();
        const auto now = std::chrono::steady_clock::now();
        const bool wall_due = p.checkpoint.every_wall_seconds > 0 &&
                              std::chrono::duration<double>(now - last_ck_wall).count() >=
                                  p.checkpoint.every_wall_seconds;
        if (sim.state().step % kStepLimitCheckSteps == 0) {  // by step: resumes check alike
            const std::string w = check_step_limit_now(p, sim.model(), sim.state(), prog.warnings);
            if (!w.empty()) {
                prog.warnings.push_back(w);
                if (!opt.quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", w.c_str());
            }
        }
        if (sim.state().time + slack >= next_ck_time || wall_due || g_stop_signal) {
            checkpoint();
            last_ck_wall = now;
            while (next_ck_time <= sim.state().time + slack) next_ck_time += ck_dt;
            if (g_stop_signal)
                throw Interrupted("interrupted by signal " + std::to_string(g_stop_signal) +
                                  " at step " + std::to_string(sim.state().step) +
                                  ", t = " + std::to_string(sim.state().time) +
                                  "; checkpoint written, continue with --resume");
        }
        if (!opt.quiet && (sim.state().step & 255) == 0) {
            const double since = std::chrono::duration<double>(now - last_report).count();
            if (since >= (tty ? 1.0 : 30.0)) {
                last_report = now;
                const double el = std::chrono::duration<double>(now - t0).count();
                const double frac = sim.state().time / duration;
                const double rate = static_cast<double>(sim.state().step - step0) / el;
                const double eta =
                    rate > 0 ? (duration - sim.state().time) / sim.observables().dt / rate : 0.0;
                std::fprintf(
                    stderr,
                    "%st = %.1f / %.1f (%.1f%%)  %.0f steps/s  ETA %.0f s  dt %.3g  mu_f %.4f%s",
                    tty ? "\r" : "", sim.state().time, duration, 100.0 * frac, rate, eta,
                    sim.observables().dt, sim.observables().mu_f, tty ? "" : "\n");
            }
        }
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (tty) std::fprintf(stderr, "\n");
    checkpoint();  // the end state: a finished run can be extended with --resume
    // The outputs end with a sample at the final time; the checkpointed series does not (a run
    // extended from it must see exactly the samples an uninterrupted run takes).
    RunProgress final = prog;
    if (final.series.size() == 0 || final.series.column("t").back() != sim.observables().time)
        final.series.append(sim);

    nlohmann::json summary =
        make_summary(sc, sim, final, Invocation{wall, sim.state().step - step0, opt.threads});
    if (!opt.sweep_case.is_null()) summary["sweep_case"] = opt.sweep_case;
    write_file_atomic((out / "timeseries.csv").string(), final.series.csv());
    write_series_h5((out / "timeseries.h5").string(), final.series);
    write_file_atomic(summary_path, dump_json(summary));
    return summary;
}

}  // namespace lsm::io
