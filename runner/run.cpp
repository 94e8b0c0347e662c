#include "run.hpp"

#include <omp.h>

#include <cstdio>
#include <filesystem>

#include "files.hpp"
#include "memory.hpp"
#include "output_dir.hpp"
#include "outputs.hpp"
#include "resume.hpp"
#include "snapshots.hpp"
#include "step_limit.hpp"
#include "summary.hpp"
#include "thread_tuner.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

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

// The step, with the step limit's warnings added to a blow-up's diagnosis.
void step_or_diagnose(Simulation& sim, const RunProgress& progress) {
    try {
        sim.step();
    } catch (const NumericalFailure& e) {
        throw NumericalFailure(with_step_limit_warnings(e.what(), progress.warnings));
    }
}

// A fresh run's warnings: the step limit's (step_limit.hpp), then the loader's (Eq. 38).
void start_warnings(const StepLimitCheck& limit, const LoadedScenario& sc, bool quiet,
                    RunProgress& progress) {
    if (!quiet)
        std::fprintf(stderr,
                     "lsm-runner: step limit 2/omega_max = %.6g under the normal load (%.6g "
                     "unloaded)\n",
                     limit.limit_loaded, limit.limit_initial);
    for (const auto* list : {&limit.warnings, &sc.warnings})
        for (const std::string& w : *list) {
            progress.warnings.push_back(w);
            if (!quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", w.c_str());
        }
}

// A resumed run of a scenario that has already completed: nothing to do; the summary of the
// run that did the work stays as it is.
nlohmann::json completed_summary(const OutputDir& dir, bool quiet) {
    if (!quiet)
        std::fprintf(stderr, "lsm-runner: %s is a completed run of this scenario\n",
                     dir.summary_path().c_str());
    return nlohmann::json::parse(read_regular_file(dir.summary_path(), 64u << 20));
}

// The State and progress to step from: the newest usable checkpoint, or the fresh start.
void start_or_resume(const LoadedScenario& sc, const RunOptions& opt, const OutputDir& dir,
                     Simulation& sim, RunProgress& prog) {
    if (opt.resume)
        resume_from_newest(sc, dir.checkpoints(), sim, prog, opt.quiet);
    else
        prepare_fresh_start(sc, dir.checkpoints(), fs::exists(dir.summary_path()));
    // A stale summary must not survive a run that fails; removed only now that the run is
    // going to step (a refused resume leaves it). So must the time series written beside it
    // (a resumed run writes them again at its end, from its checkpointed series) and, for a
    // fresh run, an earlier run's snapshots and their indexes, which this run's would join.
    std::error_code ec;
    fs::remove(dir.summary_path(), ec);
    for (const char* name : {"timeseries.csv", "timeseries.h5"}) fs::remove(dir.path() / name, ec);
    if (!opt.resume) remove_snapshots(dir.path().string());
}

// After a stop signal's checkpoint: the run ends (exit 5).
[[noreturn]] void stop_interrupted(const State& s) {
    throw Interrupted("interrupted by signal " + std::to_string(g_stop_signal) + " at step " +
                      std::to_string(s.step) + ", t = " + std::to_string(s.time) +
                      "; checkpoint written, continue with --resume");
}

// The outputs written once the steps are done: the summary last, so that a summary is there
// only when everything else is.
nlohmann::json write_final_outputs(const LoadedScenario& sc, const RunOptions& opt,
                                   const OutputDir& dir, const Simulation& sim,
                                   const RunProgress& progress, const Invocation& inv,
                                   const GrainBodies& grains) {
    // The outputs end with a sample at the final time; the checkpointed series does not (a run
    // extended from it must see exactly the samples an uninterrupted run takes).
    RunProgress final = progress;
    if (final.series.size() == 0 || final.series.column("t").back() != sim.observables().time)
        final.series.append(sim, progress.grains.motion);
    nlohmann::json summary = make_summary(sc, sim, final, inv, grains);
    // The end-of-run warnings (the summary's beyond those the run already printed).
    if (!opt.quiet && summary.contains("warnings"))
        for (std::size_t k = progress.warnings.size(); k < summary["warnings"].size(); ++k)
            std::fprintf(stderr, "lsm-runner: warning: %s\n",
                         summary["warnings"][k].get<std::string>().c_str());
    if (!opt.sweep_case.is_null()) summary["sweep_case"] = opt.sweep_case;
    write_file_atomic((dir.path() / "timeseries.csv").string(), final.series.csv());
    write_series_h5((dir.path() / "timeseries.h5").string(), final.series);
    write_file_atomic(dir.summary_path(), dump_json(summary));
    return summary;
}

}  // namespace

bool completed_run_of(const std::string& out_dir, const std::string& scenario_sha256) {
    return summary_of((fs::path(out_dir) / "summary.json").string(), scenario_sha256);
}

volatile std::sig_atomic_t g_stop_signal = 0;

nlohmann::json run_scenario(const LoadedScenario& sc, const RunOptions& opt) {
    omp_set_num_threads(opt.threads);
    check_memory(sc);  // before anything is allocated or written
    // Built before anything is written: a step above the lattice's measured limit is refused
    // with nothing in the output directory.
    Simulation sim(build_two_blocks(sc.params));
    // The grains' reference shapes: the State the lattice is built with (before any resume).
    GrainRecorder grains(sim.model(), sim.state());
    const StepLimitCheck step_limit = check_step_limit(sc, sim.model(), sim.state());
    const OutputDir dir(opt.out_dir, opt.quiet);
    if (opt.resume && completed_run_of(opt.out_dir, sc.sha256))
        return completed_summary(dir, opt.quiet);
    RunProgress prog;
    start_warnings(step_limit, sc, opt.quiet, prog);  // a resumed run has them from its start
    start_or_resume(sc, opt, dir, sim, prog);
    grains.start(sim.state(), prog.grains);

    const auto t0 = Clock::now();
    const std::int64_t step0 = sim.state().step;
    const double duration = sc.run.duration;
    const SeriesSampler sampler(sc);
    const EventRecorder events(sim.model());
    SnapshotWriter snapshots(dir.path(), sc, sim.state(), grains.bodies(), prog.grains);
    CheckpointWriter checkpoints(dir.checkpoints(), sc, sim.state(), t0);
    const StepLimitMonitor step_limit_monitor(sc, opt.quiet);
    ProgressReporter progress(opt.quiet, duration, step0, t0);
    snapshots.at_start(sim);
    ThreadTuner tuner(parallel_thresholds(), opt.tune_threads && opt.threads > 1);
    // The thresholds as they were before the run, whatever it ends with (a later run or
    // Simulation on this thread starts from them, not from the tuner's last choice).
    struct Restore {
        ParallelThresholds saved = parallel_thresholds();
        ~Restore() { parallel_thresholds() = saved; }
    } restore_thresholds;
    while (steps_remain(sim.state(), duration)) {
        parallel_thresholds() = tuner.current();
        const auto step_start = Clock::now();
        step_or_diagnose(sim, prog);
        tuner.after_step(std::chrono::duration<double>(Clock::now() - step_start).count());
        grains.after_step(sim, prog.grains);  // before the series and events, which read it
        sampler.after_step(sim, prog);
        events.after_step(sim, prog);
        snapshots.after_step(sim);
        const auto now = Clock::now();
        step_limit_monitor.after_step(sim, prog);
        if (checkpoints.due(sim.state(), now, g_stop_signal != 0)) {
            checkpoints.write(sim, prog, now);
            if (g_stop_signal) stop_interrupted(sim.state());
        }
        progress.after_step(sim, now);
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    progress.finish();
    snapshots.at_end(sim);
    checkpoints.write(sim, prog, Clock::now());  // the end: a finished run can be extended
    return write_final_outputs(
        sc, opt, dir, sim, prog,
        Invocation{wall, sim.state().step - step0, opt.threads, grains.seconds(), tuner.counters()},
        grains.bodies());
}

}  // namespace lsm::io
