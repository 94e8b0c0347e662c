// The outputs a run writes while it steps, one small writer each with its own cadence: after
// every step the run loop asks each whether it is due. Adding an output is one class here and
// one line in run_scenario.
//
// Model-time cadences compare with a slack of 1e-6 dt: model time is a sum of steps.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

#include "checkpoint.hpp"
#include "grains.hpp"
#include "lsm/stepper.hpp"
#include "scenario.hpp"

namespace lsm::io {

using Clock = std::chrono::steady_clock;

// The time series: a sample after the first step at or past each multiple of
// output.sample_interval (the cursor lives in RunProgress, so resumed runs sample alike).
class SeriesSampler {
  public:
    explicit SeriesSampler(const ScenarioValues& v) : v_(v) {}
    void after_step(const Simulation& sim, RunProgress& progress) const;

  private:
    const ScenarioValues& v_;
};

// The event catalogue (events.hpp): every step's record goes to the detector in RunProgress
// (checkpointed with it, so resumed runs catalogue alike), whatever the sampling interval. After
// the GrainRecorder (grains.hpp): the record carries the grains' contact split of the step.
class EventRecorder {
  public:
    explicit EventRecorder(const Model& m) : rule_(EventRule::of(m)) {}
    void after_step(const Simulation& sim, RunProgress& progress) const {
        progress.events.observe(rule_, step_record(sim, progress.grains.motion));
    }

  private:
    EventRule rule_;
};

// Particle snapshots every output.snapshot_interval (0: none), numbered by the multiple of the
// interval they stand for, so that a resumed run continues the numbering; the XDMF index is
// rewritten with each. Each carries its grains' rotation and angular velocity (`grains`, with
// the whole turns in `progress`).
class SnapshotWriter {
  public:
    SnapshotWriter(const std::filesystem::path& out_dir, const ScenarioValues& v, const State& s,
                   const GrainBodies& grains, const GrainProgress& progress);
    void at_start(const Simulation& sim);  // a fresh run's snapshot of t = 0
    void after_step(const Simulation& sim);
    // The final state, as snap_final.h5, unless the last snapshot already is of it.
    void at_end(const Simulation& sim);

  private:
    void write(const Simulation& sim, const std::string& name);
    std::filesystem::path out_;
    const ScenarioValues& v_;
    const GrainBodies& grains_;
    const GrainProgress& grain_progress_;
    double next_ = 0.0;
    std::int64_t last_written_step_ = -1;
};

// Checkpoints every checkpoint.every_model_time (0: none), every every_wall_seconds of wall
// time (0: none), and when a stop signal arrived; the newest checkpoint.keep are kept.
class CheckpointWriter {
  public:
    CheckpointWriter(const std::filesystem::path& ckdir, const LoadedScenario& sc, const State& s,
                     Clock::time_point start);
    bool due(const State& s, Clock::time_point now, bool stop_signal) const;
    void write(const Simulation& sim, const RunProgress& progress, Clock::time_point now);

  private:
    std::filesystem::path ckdir_;
    const LoadedScenario& sc_;
    double next_time_ = 0.0;
    Clock::time_point last_wall_;
};

// The step limit measured again every kStepLimitCheckSteps steps (by step, so that a resumed
// run measures where an uninterrupted one does); a new warning goes into the progress.
class StepLimitMonitor {
  public:
    StepLimitMonitor(const ScenarioValues& v, bool quiet) : v_(v), quiet_(quiet) {}
    void after_step(const Simulation& sim, RunProgress& progress) const;

  private:
    const ScenarioValues& v_;
    bool quiet_;
};

// Progress on stderr: each second on a terminal (one line rewritten), every 30 s otherwise.
class ProgressReporter {
  public:
    ProgressReporter(bool quiet, double duration, std::int64_t step0, Clock::time_point start);
    void after_step(const Simulation& sim, Clock::time_point now);
    void finish() const;  // ends the terminal's line

  private:
    bool quiet_, tty_;
    double duration_;
    std::int64_t step0_;
    Clock::time_point start_, last_;
};

}  // namespace lsm::io
