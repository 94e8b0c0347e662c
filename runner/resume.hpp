// Where a run starts: from the newest usable checkpoint of this scenario (--resume), or fresh
// beside whatever checkpoints the directory holds, under one rule for a checkpoint of another
// scenario. Also the checkpoint files' names, listing and pruning.
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "checkpoint.hpp"
#include "lsm/stepper.hpp"
#include "scenario.hpp"

namespace lsm::io {

// Checkpoint files are named by step (ckpt_<12 digits>.h5), so that lexical order is
// chronological; list_checkpoints returns them in that order.
std::string checkpoint_name(std::int64_t step);
std::vector<std::filesystem::path> list_checkpoints(const std::filesystem::path& dir);
void remove_checkpoint(const std::filesystem::path& checkpoint);  // and its checksum

// Fields of the resolved scenario that must agree between a checkpoint and the scenario that
// resumes it: all but those the schema marks x-resume-safe.
std::vector<std::string> unsafe_differences(const nlohmann::json& a, const nlohmann::json& b);

// --resume: puts the newest usable checkpoint's State and progress into `sim` and `progress`
// (damaged files and States that do not fit the model are skipped for older ones). A
// checkpoint of another scenario is a ScenarioError (exit 2); none usable, an OutputError;
// none at all, a fresh start (returns false).
bool resume_from_newest(const LoadedScenario& scenario, const std::filesystem::path& ckdir,
                        Simulation& sim, RunProgress& progress, bool quiet);

// A fresh run beside existing checkpoints: another scenario's are refused (exit 2) and so are
// those of an unfinished run of this scenario (its only copy of that work); only a finished
// run's (`finished`: its summary exists) are superseded, i.e. removed.
void prepare_fresh_start(const LoadedScenario& scenario, const std::filesystem::path& ckdir,
                         bool finished);

}  // namespace lsm::io
