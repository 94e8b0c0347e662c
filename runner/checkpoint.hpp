// HDF5 checkpoints (SPEC §9): one self-describing file per checkpoint, written atomically
// (temporary name in the same directory, fsync, rename, fsync of the directory), holding the
// whole State (for_each_state_field), the runner's progress (time series so far, sampling
// cursor, resume count), the scenario (text, resolved document, hash), versions and digests
// that the reader verifies. Also the HDF5 time-series file.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "lsm/state.hpp"
#include "lsm/stepper.hpp"
#include "series.hpp"

namespace lsm::io {

inline constexpr int kCheckpointFormatVersion = 1;

// A checkpoint that cannot be used: missing, truncated, damaged, or from another format.
struct CheckpointError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Runner state that shapes the outputs, checkpointed beside the State.
struct RunProgress {
    Series series;
    double next_sample = 0.0;
    std::int64_t resumes = 0;
    std::int64_t resumed_from_step = 0;
    std::vector<std::string> warnings;
};

struct CheckpointData {
    State state;
    Observables observables;  // of the last step: the summary of a run resumed at its end
    RunProgress progress;
    nlohmann::json resolved;  // the scenario the checkpoint was written for
    std::string scenario_sha256;
    std::string code_version;
};

// Throws OutputError when the file cannot be written (the final name is then untouched).
void write_checkpoint(const std::string& path, const State& state, const Observables& obs,
                      const RunProgress& progress, const std::string& scenario_text,
                      const nlohmann::json& resolved, const std::string& scenario_sha256);

// Throws CheckpointError naming the reason; verifies format, versions and both digests.
CheckpointData read_checkpoint(const std::string& path);

// Where the SHA-256 of a checkpoint file is kept (written with it, verified before reading).
std::string checksum_path(const std::string& checkpoint_path);

// Time series as /timeseries/<column> 1-D float64 datasets (chunked, unlimited length, so
// tools can append), written atomically.
void write_series_h5(const std::string& path, const Series& series);

// Particle snapshot (positions and velocities as x, y = z, 0 triples, particle kind, broken
// bonds per particle, speed, friction heat per particle) for ParaView, and the XDMF index of every
// snapshot in `dir` (rebuilt from the files themselves, so it survives resumes).
void write_snapshot(const std::string& path, const Model& model, const State& state);
void write_xdmf_index(const std::string& out_dir);

}  // namespace lsm::io
