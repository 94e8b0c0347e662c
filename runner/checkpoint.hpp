// HDF5 checkpoints (docs/MODEL.md, "Checkpoints and outputs"): one self-describing file per
// checkpoint, written atomically (temporary name in the same directory, fsync, rename, fsync of the
// directory) with its SHA-256 beside it (checksum_path, files.hpp), holding the whole State
// (for_each_state_field), the runner's progress (time series so far, sampling cursor, event
// detector, grains, resume count), the scenario (text, resolved document, hash), versions and
// digests that the reader verifies.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "events.hpp"
#include "lsm/state.hpp"
#include "lsm/stepper.hpp"
#include "series.hpp"

namespace lsm::io {

// 2: the progress holds the event detector (/progress/events).
// 3: and the grains (/progress/grains: whole turns, contact split); events carry the split.
// 4: the event detector's tracker holds the slip excess's running maximum.
// 5: no variable-length strings: short ones are fixed-length attributes, the scenario's text,
//    its resolved document and the warnings byte datasets (/scenario_text, /scenario_resolved,
//    /progress/warnings), so that no heap of the file is ever followed.
inline constexpr int kCheckpointFormatVersion = 5;

// A checkpoint that cannot be used: missing, truncated, damaged, or from another format.
struct CheckpointError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Runner state that shapes the outputs, checkpointed beside the State.
struct RunProgress {
    Series series;
    double next_sample = 0.0;
    EventDetector events;  // the step-level event catalogue and its running state
    GrainProgress grains;  // the grains' whole turns and contact split (grains.hpp)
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

}  // namespace lsm::io
