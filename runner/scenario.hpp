// Scenario loading: YAML text -> validated, defaulted document -> lsm::Params (what the core
// reads) and RunSettings (what only the runner reads).
//
// The schema compiled in from schemas/scenario.schema.json is the contract (see schema.hpp for
// the typing rules and docs/SCENARIO.md for the reference). Every problem with a scenario is a
// ScenarioError whose what() is
//
//     <file>:<line>:<column>: <key.path>: <message>
//
// with a 1-based line and byte column. The key path part is left out when no key applies (a
// syntax error, an empty file). Errors about the file as a whole (missing, a directory,
// unreadable, too large, empty) have line 0 and column 0. An error in a --set override names
// the source "--set <override>" with line 1 and the column inside the override text, e.g.
// "--set material.mu=abc:1:13: material.mu: expected a number, got 'abc'".
#pragma once

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "lsm/params.hpp"
#include "schema.hpp"

namespace lsm::io {

struct ScenarioError : std::runtime_error {
    ScenarioError(std::string file_, int line_, int column_, std::string key_path_,
                  std::string message_);
    ScenarioError(const Location& where, std::string key_path_, std::string message_);
    std::string file;      // file path, display name, or "--set <override>"
    int line;              // 1-based; 0 when no position applies
    int column;            // 1-based byte column; 0 when no position applies
    std::string key_path;  // "material.r_break.block"; empty when no key applies
    std::string message;   // the bare message, without location and key path
    // The scenario's further errors, each "<file>:<line>:<column>: <key.path>: <message>", in
    // the order found (what() is the first error alone; lsm-runner prints them all), at most
    // kMaxReportedErrors - 1 of them and then a line saying how many more there were.
    std::vector<std::string> further;
};

// Errors of one scenario reported together, at most (schema, type and range errors of every
// key, then the semantic checks when the document could be resolved).
inline constexpr std::size_t kMaxReportedErrors = 20;

// Scenario files larger than this are refused before they are parsed.
inline constexpr std::size_t kMaxScenarioBytes = 4u * 1024u * 1024u;
// Largest lattice the loader lets through (nx * 2 * block_rows particles).
inline constexpr long long kMaxParticles = 16'777'216;

// What only the runner reads of a scenario; the core never sees it. Times are model time
// (sqrt(M/k)) unless named wall.
// Every default must equal the schema's (ScenarioSchema.DefaultsMatchParams).
struct OutputSettings {
    double sample_interval = 10.0;   // model time between samples of mu_f and the ledger
    double event_min_drop = 0.05;    // lowest edge of the event-size histogram (not detection),
                                     // a drop of mu_f (Eq. 95), dimensionless
    double snapshot_interval = 0.0;  // model time between particle snapshots (0: none)
};

struct CheckpointSettings {
    double every_model_time = 10000.0;  // model time between checkpoints (0: off)
    double every_wall_seconds = 600.0;  // wall-clock seconds between checkpoints (0: off)
    int keep = 3;                       // newest checkpoints kept
};

// How the checks of the step against its stability limits answer (the loader's and
// step_limit.hpp's): refuse, or warn.
struct StepCheckSettings {
    bool allow_unstable_dt = false;   // time.allow_unstable_dt: accept dt >= 2/sqrt(6) and dt at
                                      // or above the measured step limit (stability studies)
    double step_limit_margin = 0.01;  // time.step_limit_margin: warn within this fraction of
                                      // the measured step limit (lsm/stability.hpp)
    bool enforce_cundall_dt_bound = false;  // friction.cundall.enforce_dt_bound: refuse a run
                                            // whose dt/2 violates Eq. 38 (else warn)
};

struct RunSettings {
    std::string name = "unnamed";  // names the output directory runs/<name> and the summary
    double duration = 20000.0;     // time.duration: model time to simulate
    OutputSettings output;
    CheckpointSettings checkpoint;
    StepCheckSettings checks;
};

// A scenario's values: the core's and the runner's, both filled from the resolved document by
// the one binding table (scenario_bindings()).
struct ScenarioValues {
    lsm::Params params;
    RunSettings run;
};

struct LoadedScenario : ScenarioValues {
    std::string source;       // file path or display name
    std::string text;         // the original YAML text
    nlohmann::json resolved;  // validated document with defaults filled in and --set applied
    std::string sha256;       // hex SHA-256 of resolved.dump() (compact, keys sorted, UTF-8)
    // Where each key path given in the file or by --set was written ("" is the top level).
    // Defaulted keys are absent; scenario_error_at() falls back to the nearest parent.
    std::map<std::string, Location> locations;
    // What the loader's checks found worth saying without refusing (Eq. 38's bound, say); a
    // fresh run puts them in its summary's warnings.
    std::vector<std::string> warnings;
};

// Throws ScenarioError for every problem with the file, its YAML, or its content.
LoadedScenario load_scenario_file(const std::string& path,
                                  const std::vector<std::string>& overrides = {});
LoadedScenario load_scenario_text(const std::string& text, const std::string& display_name,
                                  const std::vector<std::string>& overrides = {});

// An error about `key_path` of a loaded scenario, located where that key (or its nearest
// written parent) appears: for checks made after loading, e.g. by the core
// ("friction.method: 'lsm' is not implemented yet").
ScenarioError scenario_error_at(const LoadedScenario& scenario, const std::string& key_path,
                                const std::string& message);

// The compiled-in schema, parsed.
nlohmann::json scenario_schema();

// Resolved document -> Params and RunSettings. Every bound path must be present
// (std::invalid_argument otherwise); the document is assumed valid (it came from the loader or
// a checkpoint).
ScenarioValues values_from_resolved(const nlohmann::json& resolved);

// One schema leaf and the field of lsm::Params or RunSettings it fills. The table is the single
// mapping between the resolved document and the two; the tests walk it to check the schema
// against the C++ defaults.
struct Binding {
    std::string path;                                                 // "material.mu"
    std::function<void(ScenarioValues&, const nlohmann::json&)> set;  // resolved value -> field
    std::function<nlohmann::json(const ScenarioValues&)> get;         // field -> resolved form
    std::vector<std::string> enum_values;  // enum fields: lsm::to_string of every enumerator

    // get() of default-constructed values: +infinity as "unbreakable", enums as strings.
    nlohmann::json cpp_default() const { return get(ScenarioValues{}); }
};
const std::vector<Binding>& scenario_bindings();

}  // namespace lsm::io
