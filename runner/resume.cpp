#include "resume.hpp"

#include <algorithm>
#include <cstdio>

#include "files.hpp"
#include "schema.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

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

}  // namespace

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

void remove_checkpoint(const fs::path& ckpt) {
    std::error_code ec;
    fs::remove(ckpt, ec);
    fs::remove(checksum_path(ckpt.string()), ec);
}

bool resume_from_newest(const LoadedScenario& sc, const fs::path& ckdir, Simulation& sim,
                        RunProgress& progress, bool quiet) {
    const auto found = list_checkpoints(ckdir);
    if (found.empty() && !quiet)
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
        // The duration may grow on resume, and shrink only down to where the run has got: a
        // run already beyond the new end would be reported as completed at a time it never
        // asked for (with the same duration a checkpoint may be a step past it: the last step).
        const nlohmann::json::json_pointer duration_at("/time/duration");
        if (c.resolved.contains(duration_at) && c.resolved.at(duration_at).is_number() &&
            sc.run.duration < c.resolved.at(duration_at).get<double>() &&
            c.state.time > sc.run.duration) {
            throw scenario_error_at(
                sc, "time.duration",
                format_number(sc.run.duration) +
                    " is shorter than the run has already gone: checkpoint " +
                    it->filename().string() + " is at t = " + format_number(c.state.time) +
                    " (written with time.duration = " +
                    format_number(c.resolved.at(duration_at).get<double>()) +
                    "). A resumed run only goes on: give a duration of at least " +
                    format_number(c.state.time) +
                    ", or start afresh in another --out; nothing was changed");
        }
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
        progress = std::move(c.progress);
        progress.resumes += 1;
        progress.resumed_from_step = sim.state().step;
        loaded = true;
        if (!quiet)
            std::fprintf(stderr, "lsm-runner: resuming from %s (step %lld, t = %.6g)\n",
                         it->c_str(), static_cast<long long>(sim.state().step), sim.state().time);
    }
    if (!loaded) throw OutputError("no usable checkpoint in " + ckdir.string());
    return !found.empty();
}

void prepare_fresh_start(const LoadedScenario& sc, const fs::path& ckdir, bool finished) {
    const auto found = list_checkpoints(ckdir);
    // A fresh run beside checkpoints: those of another scenario are never mixed with (nor
    // pruned as older than) this run's; those of an unfinished run of this scenario are
    // its only copy of that work. Only a finished run's are superseded.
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

}  // namespace lsm::io
