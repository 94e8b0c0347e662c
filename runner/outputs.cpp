#include "outputs.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "output_dir.hpp"
#include "resume.hpp"
#include "snapshots.hpp"
#include "step_limit.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

void SeriesSampler::after_step(const Simulation& sim, RunProgress& progress) const {
    if (sim.observables().time + 1e-6 * v_.params.time.dt >= progress.next_sample) {
        progress.series.append(sim, progress.grains.motion);
        progress.next_sample += v_.run.output.sample_interval;
    }
}

SnapshotWriter::SnapshotWriter(const fs::path& out_dir, const ScenarioValues& v, const State& s,
                               const GrainBodies& grains, const GrainProgress& progress)
    : out_(out_dir), v_(v), grains_(grains), grain_progress_(progress) {
    const double every = v.run.output.snapshot_interval;
    next_ = every > 0 ? std::ceil(s.time / every) * every : std::numeric_limits<double>::infinity();
    if (s.step > 0 && next_ <= s.time) next_ += every;
}

void SnapshotWriter::at_start(const Simulation& sim) {
    if (v_.run.output.snapshot_interval > 0 && sim.state().step == 0) after_step(sim);
}

void SnapshotWriter::after_step(const Simulation& sim) {
    const double dt = v_.params.time.dt;
    if (!(sim.state().time + 1e-6 * dt >= next_)) return;
    const double every = v_.run.output.snapshot_interval;
    char name[64];
    std::snprintf(name, sizeof name, "snap_%09lld.h5",
                  static_cast<long long>(std::llround(next_ / every)));
    write(sim, name);
    while (next_ <= sim.state().time + 1e-6 * dt) next_ += every;
}

void SnapshotWriter::at_end(const Simulation& sim) {
    if (v_.run.output.snapshot_interval > 0 && last_written_step_ != sim.state().step)
        write(sim, "snap_final.h5");
}

void SnapshotWriter::write(const Simulation& sim, const std::string& name) {
    make_real_directory(out_ / "snapshots");
    SnapshotGrains g;
    grains_.particle_fields(sim.state(), grain_progress_, g.rotation, g.omega);
    write_snapshot((out_ / "snapshots" / name).string(), sim.model(), sim.state(), g,
                   sim.workspace().contacts);
    write_xdmf_index(out_.string());
    last_written_step_ = sim.state().step;
}

CheckpointWriter::CheckpointWriter(const fs::path& ckdir, const LoadedScenario& sc, const State& s,
                                   Clock::time_point start)
    : ckdir_(ckdir), sc_(sc), last_wall_(start) {
    const double every = sc.run.checkpoint.every_model_time;
    next_time_ = every > 0 ? (std::floor(s.time / every) + 1.0) * every
                           : std::numeric_limits<double>::infinity();
}

bool CheckpointWriter::due(const State& s, Clock::time_point now, bool stop_signal) const {
    const CheckpointSettings& c = sc_.run.checkpoint;
    const bool wall_due =
        c.every_wall_seconds > 0 &&
        std::chrono::duration<double>(now - last_wall_).count() >= c.every_wall_seconds;
    return s.time + 1e-6 * sc_.params.time.dt >= next_time_ || wall_due || stop_signal;
}

void CheckpointWriter::write(const Simulation& sim, const RunProgress& progress,
                             Clock::time_point now) {
    const fs::path path = ckdir_ / checkpoint_name(sim.state().step);
    write_checkpoint(path.string(), sim.state(), sim.observables(), progress, sc_.text,
                     sc_.resolved, sc_.sha256);
    auto all = list_checkpoints(ckdir_);
    while (static_cast<int>(all.size()) > sc_.run.checkpoint.keep) {  // newest one kept
        remove_checkpoint(all.front());
        all.erase(all.begin());
    }
    last_wall_ = now;
    const double every = sc_.run.checkpoint.every_model_time;
    while (next_time_ <= sim.state().time + 1e-6 * sc_.params.time.dt) next_time_ += every;
}

void StepLimitMonitor::after_step(const Simulation& sim, RunProgress& progress) const {
    if (sim.state().step % kStepLimitCheckSteps != 0) return;
    const std::string w = check_step_limit_now(v_, sim.model(), sim.state(), progress.warnings);
    if (w.empty()) return;
    progress.warnings.push_back(w);
    if (!quiet_) std::fprintf(stderr, "lsm-runner: warning: %s\n", w.c_str());
}

ProgressReporter::ProgressReporter(bool quiet, double duration, std::int64_t step0,
                                   Clock::time_point start)
    : quiet_(quiet),
      tty_(!quiet && ::isatty(STDERR_FILENO)),
      duration_(duration),
      step0_(step0),
      start_(start),
      last_(start) {}

void ProgressReporter::after_step(const Simulation& sim, Clock::time_point now) {
    if (quiet_ || (sim.state().step & 255) != 0) return;
    if (std::chrono::duration<double>(now - last_).count() < (tty_ ? 1.0 : 30.0)) return;
    last_ = now;
    const State& s = sim.state();
    const double el = std::chrono::duration<double>(now - start_).count();
    const double rate = static_cast<double>(s.step - step0_) / el;
    const double eta = rate > 0 ? (duration_ - s.time) / sim.observables().dt / rate : 0.0;
    std::fprintf(stderr,
                 "%st = %.1f / %.1f (%.1f%%)  %.0f steps/s  ETA %.0f s  dt %.3g  mu_f %.4f%s",
                 tty_ ? "\r" : "", s.time, duration_, 100.0 * s.time / duration_, rate, eta,
                 sim.observables().dt, sim.observables().mu_f, tty_ ? "" : "\n");
}

void ProgressReporter::finish() const {
    if (tty_) std::fprintf(stderr, "\n");
}

}  // namespace lsm::io
