#include "scenario.hpp"

#include <openssl/evp.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <memory>
#include <sstream>
#include <string_view>
#include <type_traits>
#include <utility>

#include "scenario_schema.hpp"

namespace lsm::io {

using nlohmann::json;

ScenarioError::ScenarioError(std::string file_, int line_, int column_, std::string key_path_,
                             std::string message_)
    : std::runtime_error(format_diagnostic(Location{file_, line_, column_}, key_path_, message_)),
      file(std::move(file_)),
      line(line_),
      column(column_),
      key_path(std::move(key_path_)),
      message(std::move(message_)) {}

ScenarioError::ScenarioError(const Location& where, std::string key_path_, std::string message_)
    : ScenarioError(where.source, where.line, where.column, std::move(key_path_),
                    std::move(message_)) {}

namespace {

// The one document of `text`. yaml-cpp 0.7's LoadAll never returns on a ',' outside a flow
// collection (",s", or "{a: 1},\nb: 2"; the fuzzer found both): the parser reports an empty
// document without consuming the ',' and LoadAll asks for the next document forever, allocating a
// null node each time (yaml-cpp issue #1040, fixed upstream in 2024 by pull request #1319). So the
// stream is walked here with a handler that only records where documents start, and the walk
// stops at the second one: every call consumes tokens or is the last. A second start that is not
// a '---' line is such a stray token. Throws YAML::ParserException with the position (0-based).
struct DocumentStarts final : YAML::EventHandler {
    std::vector<YAML::Mark> starts;
    void OnDocumentStart(const YAML::Mark& mark) override { starts.push_back(mark); }
    void OnDocumentEnd() override {}
    void OnNull(const YAML::Mark&, YAML::anchor_t) override {}
    void OnAlias(const YAML::Mark&, YAML::anchor_t) override {}
    void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t,
                  const std::string&) override {}
    void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                         YAML::EmitterStyle::value) override {}
    void OnSequenceEnd() override {}
    void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t,
                    YAML::EmitterStyle::value) override {}
    void OnMapEnd() override {}
};

enum class Documents { kNone, kOne };

Documents check_single_document(const std::string& text) {
    std::istringstream in(text);
    YAML::Parser parser(in);
    DocumentStarts seen;
    while (seen.starts.size() < 2 && parser.HandleNextDocument(seen)) {
    }
    if (seen.starts.empty()) return Documents::kNone;
    if (seen.starts.size() == 1) return Documents::kOne;
    const YAML::Mark& m = seen.starts[1];
    const std::size_t at = static_cast<std::size_t>(m.pos);
    if (text.compare(at, 3, "---") == 0)
        throw YAML::ParserException(m,
                                    "more than one YAML document ('---'); a scenario is one "
                                    "document");
    const char c = at < text.size() ? text[at] : ' ';
    throw YAML::ParserException(m, std::string("unexpected '") + c +
                                       "' outside any [ ] or { } (a stray comma or bracket?)");
}

// ---------------------------------------------------------------------------------------------
// Schema
// ---------------------------------------------------------------------------------------------

const json& schema_ref() {
    // Parsed once; a malformed compiled-in schema is a build defect, so let it throw loudly.
    static const json schema = json::parse(lsm::generated::kScenarioSchema);
    return schema;
}

const SchemaValidator& validator() {
    static const SchemaValidator v(schema_ref());
    return v;
}

bool is_object_schema(const json& s) {
    return s.value("type", "") == "object";
}

// ---------------------------------------------------------------------------------------------
// Text checks made before YAML sees the bytes: yaml-cpp would either accept binary garbage or
// fail with a message ("illegal map value") that does not name the real problem.
// ---------------------------------------------------------------------------------------------

std::string hex_byte(unsigned char c) {
    static const char* digits = "0123456789abcdef";
    return std::string("0x") + digits[c >> 4] + digits[c & 0xFu];
}

// `check_indentation` is off for --set values, which have no indentation to speak of.
void check_text(const std::string& text, const std::string& source, bool check_indentation) {
    int line = 1;
    int col = 1;
    bool at_line_start = true;  // still inside the leading whitespace of the line
    int tab_col = 0;            // column of the first tab in the leading whitespace
    auto fail = [&](const std::string& msg) { throw ScenarioError(source, line, col, "", msg); };
    for (std::size_t i = 0; i < text.size();) {
        const auto c = static_cast<unsigned char>(text[i]);
        if (c == 0) fail("NUL byte: this is not a text file");
        const std::size_t n = utf8_sequence(text, i);
        if (n == 0) fail("invalid UTF-8 (byte " + hex_byte(c) + "): scenarios must be UTF-8 text");
        if (c == '\n') {
            ++line;
            col = 1;
            at_line_start = true;
            tab_col = 0;
            ++i;
            continue;
        }
        if (c < 0x20u && c != '\t' && c != '\r')
            fail("control character " + hex_byte(c) + " is not allowed in YAML");
        if (c == 0x7Fu) fail("control character 0x7f is not allowed in YAML");
        if (at_line_start) {
            if (c == '\t') {
                if (tab_col == 0) tab_col = col;
            } else if (c != ' ' && c != '\r') {
                at_line_start = false;
                // A tab before content is indentation, which YAML forbids; before a comment
                // it is harmless.
                if (tab_col != 0 && c != '#' && check_indentation) {
                    col = tab_col;
                    fail("tab character used for indentation; YAML indents with spaces only");
                }
            }
        }
        i += n;
        col += static_cast<int>(n);  // byte columns, as yaml-cpp counts them
    }
}

// ---------------------------------------------------------------------------------------------
// --set overrides
// ---------------------------------------------------------------------------------------------

struct Override {
    std::string source;             // "--set <text>"
    std::vector<std::string> keys;  // path segments
    std::vector<int> key_cols;      // 1-based column of each segment in the override text
    YAML::Node value;
    int value_col0 = 0;  // 0-based offset of the value in the override text
};

std::string join(const std::vector<std::string>& keys, std::size_t n) {
    std::string out;
    for (std::size_t i = 0; i < n; ++i) out += (i ? "." : "") + keys[i];
    return out;
}

Override parse_override(const std::string& text) {
    Override o;
    o.source = "--set " + text;
    // The whole text, not only the value: the key path is echoed in messages too.
    check_text(text, o.source, false);
    const std::size_t eq = text.find('=');
    if (eq == std::string::npos) throw ScenarioError(o.source, 1, 1, "", "expected key.path=value");
    // Split the key path, remembering where each segment starts for error columns.
    std::size_t start = 0;
    while (start < eq && text[start] == ' ') ++start;
    std::size_t end = eq;
    while (end > start && text[end - 1] == ' ') --end;
    std::size_t seg = start;
    for (std::size_t i = start; i <= end; ++i) {
        if (i == end || text[i] == '.') {
            if (i == seg)
                throw ScenarioError(o.source, 1, static_cast<int>(seg) + 1,
                                    join(o.keys, o.keys.size()),
                                    "empty key in the path (expected key.path=value)");
            o.keys.push_back(text.substr(seg, i - seg));
            o.key_cols.push_back(static_cast<int>(seg) + 1);
            seg = i + 1;
        }
    }
    // Every segment must name a schema property, so a typo fails here with a suggestion
    // instead of being spliced in and reported as an unknown key somewhere in the file.
    const json* cur = &schema_ref();
    for (std::size_t i = 0; i < o.keys.size(); ++i) {
        const std::string path = join(o.keys, i + 1);
        if (!is_object_schema(*cur))
            throw ScenarioError(
                o.source, 1, o.key_cols[i], path,
                "'" + join(o.keys, i) + "' takes a value, it has no key '" + o.keys[i] + "'");
        const json& props = (*cur)["properties"];
        auto it = props.find(o.keys[i]);
        if (it == props.end())
            throw ScenarioError(o.source, 1, o.key_cols[i], path,
                                unknown_key_message(schema_ref(), *cur, o.keys[i]));
        cur = &*it;
    }
    const std::string value_text = text.substr(eq + 1);
    o.value_col0 = static_cast<int>(eq) + 1;
    try {
        (void)check_single_document(value_text);
        o.value = YAML::Load(value_text);
    } catch (const YAML::ParserException& e) {
        const int col = e.mark.is_null() ? o.value_col0 + 1 : o.value_col0 + e.mark.column + 1;
        throw ScenarioError(o.source, 1, col, join(o.keys, o.keys.size()),
                            "YAML syntax error in the value: " + e.msg);
    }
    return o;
}

// Puts the override into the document tree. Sections the file lacks are created; if the file
// has a non-map where a section belongs, nothing is spliced and validation reports the file's
// error.
void splice(YAML::Node& root, Override& o, std::deque<YAML::Node>& keep,
            std::vector<SplicedSubtree>& spliced) {
    // yaml-cpp nodes are references: operator= would overwrite the node it is bound to, so
    // walk with reset(), which only rebinds.
    YAML::Node cur;
    cur.reset(root);
    for (std::size_t i = 0; i + 1 < o.keys.size(); ++i) {
        if (!cur.IsMap()) return;
        YAML::Node child;
        child.reset(cur[o.keys[i]]);
        if (!child.IsDefined()) {
            keep.emplace_back(YAML::NodeType::Map);
            cur[o.keys[i]] = keep.back();
            spliced.push_back(
                SplicedSubtree{&keep.back(), o.source, 0, Location{o.source, 1, o.key_cols[i]}});
            child.reset(cur[o.keys[i]]);
        }
        cur.reset(child);
    }
    if (!cur.IsMap()) return;
    // Remove, then insert: assigning to the existing value node would also change every alias
    // of it elsewhere in the file.
    cur.remove(o.keys.back());
    keep.push_back(o.value);
    cur[o.keys.back()] = keep.back();
    spliced.push_back(SplicedSubtree{&keep.back(), o.source, o.value_col0,
                                     Location{o.source, 1, o.value_col0 + 1}});
}

// ---------------------------------------------------------------------------------------------
// Checks beyond the schema
// ---------------------------------------------------------------------------------------------

Location nearest_location(const std::map<std::string, Location>& locations,
                          const std::string& source, std::string path) {
    while (true) {
        auto it = locations.find(path);
        if (it != locations.end()) return it->second;
        if (path.empty()) return Location{source, 0, 0};
        const std::size_t dot = path.rfind('.');
        path = dot == std::string::npos ? std::string() : path.substr(0, dot);
    }
}

// Snapshots and checkpoints happen at step boundaries, so a cadence shorter than the smallest
// step cannot be honoured: its next due time would be advanced by an amount lost in rounding
// (the runner spun on 1e-300) and its file numbers overflow. The same holds for the duration:
// a step must change the model time by more than rounding.
void check_cadences(const json& r, const std::map<std::string, Location>& locations,
                    const std::string& source, double smallest_step,
                    std::vector<ScenarioError>& errors) {
    const std::string step_key =
        r["time"]["policy"] == "adaptive" ? "time.adaptive.dt_min" : "time.dt";
    // At most 1e12 steps: each then advances t by >= 1e-12 of the duration, far above the
    // 2.2e-16 relative rounding of the sum (and far beyond any run's wall time).
    const double duration = r["time"]["duration"].get<double>();
    if (duration > 1e12 * smallest_step)
        errors.emplace_back(nearest_location(locations, source, "time.duration"), "time.duration",
                            "duration " + format_number(duration) +
                                " needs more than 1e12 steps of " + step_key + " = " +
                                format_number(smallest_step));
    // (The sampling cadence is not among them: a sample interval below the step means a
    // sample after every step, and its cursor advances by one addition per step.)
    for (const char* key : {"output.snapshot_interval", "checkpoint.every_model_time"}) {
        const std::string k(key);
        const std::size_t dot = k.find('.');
        const double every = r[k.substr(0, dot)][k.substr(dot + 1)].get<double>();
        if (every > 0.0 && every < smallest_step)
            errors.emplace_back(nearest_location(locations, source, k), k,
                                format_number(every) + " is shorter than the smallest step (" +
                                    step_key + " = " + format_number(smallest_step) +
                                    "): outputs happen at step boundaries; use a value >= " +
                                    format_number(smallest_step) + ", or 0 to turn it off");
    }
}

// The loading schedule (loading.schedule): a ramp needs a schedule, and must end inside the
// segment it leads into (else a segment would never reach its own values).
void check_schedule(const json& r, const std::map<std::string, Location>& locations,
                    const std::string& source, std::vector<ScenarioError>& errors) {
    const json& l = r["loading"];
    const json& schedule = l["schedule"];
    const double ramp = l["schedule_ramp"].get<double>();
    if (ramp > 0.0 && schedule.empty())
        errors.emplace_back(nearest_location(locations, source, "loading.schedule_ramp"),
                            "loading.schedule_ramp",
                            "a ramp of " + format_number(ramp) +
                                " needs a loading.schedule to ramp between (it is empty)");
    if (!schedule.is_array()) return;
    for (std::size_t k = 1; k < schedule.size(); ++k) {
        // (A segment the schema refused may stand resolved without its duration.)
        const json& g = schedule[k];
        if (!g.is_object() || !g.contains("duration") || !g["duration"].is_number()) continue;
        const double d = g["duration"].get<double>();
        if (d > ramp) continue;
        const std::string key = "loading.schedule[" + std::to_string(k) + "].duration";
        errors.emplace_back(nearest_location(locations, source, key), key,
                            "segment " + std::to_string(k) + " lasts " + format_number(d) +
                                ", not longer than loading.schedule_ramp = " + format_number(ramp) +
                                ": it would end before reaching its values");
    }
}

// The machine spring (loading.machine_stiffness_mpa_per_r0) adds K (model units, Eq. 92) to the
// stiffness each top plate particle feels: the plate row's highest frequency is at most
// sqrt(6 + K) (the lattice's sqrt(6), docs/MODEL.md "Units and interactions", plus the
// spring), so velocity Verlet needs every step below 2/sqrt(6 + K).
void check_machine(const json& r, const std::map<std::string, Location>& locations,
                   const std::string& source, std::vector<ScenarioError>& errors) {
    const json& l = r["loading"];
    const json& k = l["machine_stiffness_mpa_per_r0"];
    if (!k.is_number() || r["time"]["allow_unstable_dt"].get<bool>()) return;
    const double K = lsm::normal_force_from_mpa(k.get<double>(), l["rho_kg_m3"].get<double>(),
                                                l["vp_km_s"].get<double>());
    const json& t = r["time"];
    const json& a = t["adaptive"];
    double largest = t["dt"].get<double>();
    if (t["policy"] == "adaptive") {
        largest = std::max(largest, a["dt_max"].get<double>());
        if (a["rule"] == "predictive") largest = std::max(largest, a["dt_stick"].get<double>());
    }
    const double limit = 2.0 / std::sqrt(6.0 + K);
    if (largest < limit) return;
    const std::string key = "loading.machine_stiffness_mpa_per_r0";
    errors.emplace_back(nearest_location(locations, source, key), key,
                        format_number(k.get<double>()) + " MPa/r0 (" + format_number(K) +
                            " in model units, Eq. 92) makes the top plate vibrate too fast for "
                            "the largest step " +
                            format_number(largest) +
                            ": velocity Verlet needs a step below "
                            "2/sqrt(6 + K) = " +
                            format_number(limit) +
                            "; use a softer spring or a smaller step, or set "
                            "time.allow_unstable_dt to run it anyway");
}

// Appends every error it finds to `errors`.
void check_semantics(const json& r, const std::map<std::string, Location>& locations,
                     const std::string& source, std::vector<ScenarioError>& errors) {
    check_schedule(r, locations, source, errors);
    // Refuse absurd lattices here, before anything allocates: each bound alone is sane, their
    // product is not.
    const long long nx = r["geometry"]["nx"].get<long long>();
    const long long rows = r["geometry"]["block_rows"].get<long long>();
    const json& gouge = r["geometry"]["gouge"];
    const long long gouge_rows = gouge["rows"].get<long long>();
    const long long particles = nx * (2 * rows + gouge_rows);
    if (particles > kMaxParticles)
        errors.emplace_back(nearest_location(locations, source, "geometry"), "geometry",
                            "the lattice would have " + std::to_string(particles) +
                                " particles (nx " + std::to_string(nx) + " x (2 x block_rows " +
                                std::to_string(rows) + " + gouge.rows " +
                                std::to_string(gouge_rows) + ")); the limit is " +
                                std::to_string(kMaxParticles));
    // The plate rows and their neighbours must stay in their blocks (a profile reaching a plate
    // would bond the plate to the gouge or cut it).
    const double amplitude = r["geometry"]["fault"]["amplitude"].get<double>();
    const double max_amplitude = static_cast<double>(rows - 2) * std::sqrt(3.0) / 2.0;
    if (amplitude >= max_amplitude)
        errors.emplace_back(
            nearest_location(locations, source, "geometry.fault.amplitude"),
            "geometry.fault.amplitude",
            "amplitude " + format_number(amplitude) +
                " reaches the plates: it must be < (block_rows - 2) * sqrt(3)/2 = " +
                format_number(max_amplitude) + " r0");
    if (gouge_rows > 0) {
        if (gouge_rows < 2)
            errors.emplace_back(nearest_location(locations, source, "geometry.gouge.rows"),
                                "geometry.gouge.rows",
                                "a gouge layer needs at least 2 rows (the smallest grain, a "
                                "triangle, spans two), got " +
                                    std::to_string(gouge_rows));
        double total = 0.0;
        for (const auto& [shape, w] : gouge["weights"].items()) total += w.get<double>();
        if (!(total > 0.0))
            errors.emplace_back(nearest_location(locations, source, "geometry.gouge.weights"),
                                "geometry.gouge.weights",
                                "every grain weight is 0: no grain shape could be drawn");
    }
    // The lattice vibration limit (docs/MODEL.md, "Units and interactions"): above 2/sqrt(6)
    // velocity Verlet is unstable.
    if (!r["time"]["allow_unstable_dt"].get<bool>()) {
        const double dt = r["time"]["dt"].get<double>();
        if (dt >= lsm::kLatticeDtLimit)
            errors.emplace_back(
                nearest_location(locations, source, "time.dt"), "time.dt",
                "must be < 2/sqrt(6) = 0.8165 (the lattice vibration limit: velocity "
                "Verlet is unstable above it), got " +
                    format_number(dt) + "; set time.allow_unstable_dt to run it anyway");
    }
    check_machine(r, locations, source, errors);
    // The adaptive step's bounds must be ordered (Eq. 98): dt_min <= dt0 <= dt_max.
    const json& a = r["time"]["adaptive"];
    const double dt_min = a["dt_min"].get<double>(), dt0 = a["dt0"].get<double>(),
                 dt_max = a["dt_max"].get<double>();
    check_cadences(r, locations, source,
                   r["time"]["policy"] == "adaptive" ? dt_min : r["time"]["dt"].get<double>(),
                   errors);
    if (dt_min > dt_max)
        errors.emplace_back(
            nearest_location(locations, source, "time.adaptive.dt_min"), "time.adaptive.dt_min",
            "dt_min " + format_number(dt_min) + " exceeds dt_max " + format_number(dt_max));
    if (dt0 < dt_min || dt0 > dt_max)
        errors.emplace_back(nearest_location(locations, source, "time.adaptive.dt0"),
                            "time.adaptive.dt0",
                            "dt0 " + format_number(dt0) + " must lie within [dt_min, dt_max] = [" +
                                format_number(dt_min) + ", " + format_number(dt_max) + "]");
    // The predictive rule's stick-phase step is the largest it takes: not below dt_max.
    const double dt_stick = a["dt_stick"].get<double>();
    if (a["rule"] == "predictive" && dt_stick < dt_max)
        errors.emplace_back(
            nearest_location(locations, source, "time.adaptive.dt_stick"), "time.adaptive.dt_stick",
            "dt_stick " + format_number(dt_stick) + " is below dt_max " + format_number(dt_max) +
                " (the predictive rule's stick step "
                "must be its largest)");
}

std::string sha256_hex(const std::string& data) {
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    if (EVP_Digest(data.data(), data.size(), md, &len, EVP_sha256(), nullptr) != 1)
        throw std::runtime_error("OpenSSL EVP_Digest(SHA-256) failed");
    static const char* digits = "0123456789abcdef";
    std::string hex;
    for (unsigned int i = 0; i < len; ++i) {
        hex += digits[md[i] >> 4];
        hex += digits[md[i] & 0xFu];
    }
    return hex;
}

// ---------------------------------------------------------------------------------------------
// Bindings. Accessors are generic lambdas `[](auto& v) -> auto& { return v.params.x.y; }` so
// one accessor serves both the setter (ScenarioValues&) and the getter (const ScenarioValues&).
// ---------------------------------------------------------------------------------------------

template <class Access>
Binding number_binding(std::string path, Access access) {
    Binding b;
    b.path = std::move(path);
    b.set = [access](ScenarioValues& p, const json& v) { access(p) = v.get<double>(); };
    b.get = [access](const ScenarioValues& p) { return json(access(p)); };
    return b;
}

template <class Access>
Binding integer_binding(std::string path, Access access) {
    Binding b;
    b.path = std::move(path);
    b.set = [access](ScenarioValues& p, const json& v) {
        access(p) = v.get<std::remove_reference_t<decltype(access(p))>>();
    };
    b.get = [access](const ScenarioValues& p) { return json(access(p)); };
    return b;
}

template <class Access>
Binding string_binding(std::string path, Access access) {
    Binding b;
    b.path = std::move(path);
    b.set = [access](ScenarioValues& p, const json& v) { access(p) = v.get<std::string>(); };
    b.get = [access](const ScenarioValues& p) { return json(access(p)); };
    return b;
}

template <class Access>
Binding boolean_binding(std::string path, Access access) {
    Binding b;
    b.path = std::move(path);
    b.set = [access](ScenarioValues& p, const json& v) { access(p) = v.get<bool>(); };
    b.get = [access](const ScenarioValues& p) { return json(access(p)); };
    return b;
}

// `all` lists every enumerator; the test checks it against the schema's enum.
template <class E, class Access>
Binding enum_binding(std::string path, Access access, std::initializer_list<E> all) {
    Binding b;
    b.path = std::move(path);
    const std::vector<E> values(all);
    for (E e : values) b.enum_values.emplace_back(lsm::to_string(e));
    b.set = [access, values, p0 = b.path](ScenarioValues& p, const json& v) {
        const std::string s = v.get<std::string>();
        for (E e : values) {
            if (s == lsm::to_string(e)) {
                access(p) = e;
                return;
            }
        }
        throw std::invalid_argument("'" + s + "' is not a value of " + p0);
    };
    b.get = [access](const ScenarioValues& p) { return json(lsm::to_string(access(p))); };
    return b;
}

// r_break: a number of r0, "unbreakable" for +infinity (no break test at all), or "unbonded"
// (kUnbonded: no bond at all; the schema allows it only between grains and gouge-block).
template <class Access>
Binding break_binding(std::string path, Access access) {
    Binding b;
    b.path = std::move(path);
    b.set = [access](ScenarioValues& p, const json& v) {
        if (v.is_string())
            access(p) = v.get<std::string>() == "unbonded" ? lsm::kUnbonded : lsm::kUnbreakable;
        else
            access(p) = v.get<double>();
    };
    b.get = [access](const ScenarioValues& p) {
        const double r = access(p);
        if (r == lsm::kUnbonded) return json("unbonded");
        return std::isinf(r) ? json("unbreakable") : json(r);
    };
    return b;
}

// loading.machine_stiffness_mpa_per_r0: a number of MPa/r0, or "rigid" for kRigidMachine (no
// spring: the prescribed plate motion).
Binding machine_binding() {
    Binding b;
    b.path = "loading.machine_stiffness_mpa_per_r0";
    b.set = [](ScenarioValues& p, const json& v) {
        p.params.loading.machine_stiffness_mpa_per_r0 =
            v.is_string() ? lsm::kRigidMachine : v.get<double>();
    };
    b.get = [](const ScenarioValues& p) {
        const double k = p.params.loading.machine_stiffness_mpa_per_r0;
        return std::isinf(k) ? json("rigid") : json(k);
    };
    return b;
}

// loading.schedule: segments as objects, a key left out (kInherit, NaN) absent both ways.
Binding schedule_binding() {
    Binding b;
    b.path = "loading.schedule";
    b.set = [](ScenarioValues& p, const json& v) {
        std::vector<LoadSegment>& out = p.params.loading.schedule;
        out.clear();
        for (const json& g : v) {
            LoadSegment seg;
            seg.duration = g.at("duration").get<double>();
            if (g.contains("plate_speed_vp"))
                seg.plate_speed_vp = g["plate_speed_vp"].get<double>();
            if (g.contains("sigma_n_mpa")) seg.sigma_n_mpa = g["sigma_n_mpa"].get<double>();
            out.push_back(seg);
        }
    };
    b.get = [](const ScenarioValues& p) {
        json out = json::array();
        for (const LoadSegment& seg : p.params.loading.schedule) {
            json g = {{"duration", seg.duration}};
            if (!std::isnan(seg.plate_speed_vp)) g["plate_speed_vp"] = seg.plate_speed_vp;
            if (!std::isnan(seg.sigma_n_mpa)) g["sigma_n_mpa"] = seg.sigma_n_mpa;
            out.push_back(g);
        }
        return out;
    };
    return b;
}

std::vector<Binding> make_bindings() {
    using lsm::DtPolicy;
    using lsm::DtRule;
    using lsm::FrictionMethod;
    using lsm::LoadMode;
    std::vector<Binding> t;
    t.push_back(string_binding(
        "name", [](auto& v) -> auto& { return v.run.name; }));
    t.push_back(integer_binding(
        "geometry.nx", [](auto& v) -> auto& { return v.params.geometry.nx; }));
    t.push_back(integer_binding(
        "geometry.block_rows", [](auto& v) -> auto& { return v.params.geometry.block_rows; }));
    t.push_back(integer_binding(
        "geometry.seed", [](auto& v) -> auto& { return v.params.geometry.seed; }));
    t.push_back(number_binding(
        "geometry.fault.amplitude",
        [](auto& v) -> auto& { return v.params.geometry.fault.amplitude; }));
    t.push_back(number_binding(
        "geometry.fault.correlation_length",
        [](auto& v) -> auto& { return v.params.geometry.fault.correlation_length; }));
    t.push_back(integer_binding(
        "geometry.gouge.rows", [](auto& v) -> auto& { return v.params.geometry.gouge.rows; }));
    t.push_back(number_binding(
        "geometry.gouge.jitter", [](auto& v) -> auto& { return v.params.geometry.gouge.jitter; }));
    t.push_back(number_binding(
        "geometry.gouge.weights.triangle",
        [](auto& v) -> auto& { return v.params.geometry.gouge.weight_triangle; }));
    t.push_back(number_binding(
        "geometry.gouge.weights.diamond",
        [](auto& v) -> auto& { return v.params.geometry.gouge.weight_diamond; }));
    t.push_back(number_binding(
        "geometry.gouge.weights.hexagon",
        [](auto& v) -> auto& { return v.params.geometry.gouge.weight_hexagon; }));
    t.push_back(number_binding(
        "geometry.gouge.weights.elongated_hexagon",
        [](auto& v) -> auto& { return v.params.geometry.gouge.weight_elongated_hexagon; }));
    t.push_back(number_binding(
        "material.mu", [](auto& v) -> auto& { return v.params.material.mu; }));
    t.push_back(number_binding(
        "material.viscosity", [](auto& v) -> auto& { return v.params.material.viscosity; }));
    t.push_back(break_binding(
        "material.r_break.block",
        [](auto& v) -> auto& { return v.params.material.r_break.block; }));
    t.push_back(break_binding(
        "material.r_break.grain",
        [](auto& v) -> auto& { return v.params.material.r_break.grain; }));
    t.push_back(break_binding(
        "material.r_break.between_grains",
        [](auto& v) -> auto& { return v.params.material.r_break.between_grains; }));
    t.push_back(break_binding(
        "material.r_break.gouge_block",
        [](auto& v) -> auto& { return v.params.material.r_break.gouge_block; }));
    t.push_back(number_binding(
        "loading.sigma_n_mpa", [](auto& v) -> auto& { return v.params.loading.sigma_n_mpa; }));
    t.push_back(number_binding(
        "loading.rho_kg_m3", [](auto& v) -> auto& { return v.params.loading.rho_kg_m3; }));
    t.push_back(number_binding(
        "loading.vp_km_s", [](auto& v) -> auto& { return v.params.loading.vp_km_s; }));
    t.push_back(number_binding(
        "loading.plate_speed_vp",
        [](auto& v) -> auto& { return v.params.loading.plate_speed_vp; }));
    t.push_back(schedule_binding());
    t.push_back(number_binding(
        "loading.schedule_ramp", [](auto& v) -> auto& { return v.params.loading.schedule_ramp; }));
    t.push_back(machine_binding());
    t.push_back(enum_binding("loading.normal_load_mode",
                             [](auto& v) -> auto& { return v.params.loading.mode; },
                             {LoadMode::independent, LoadMode::symmetric}));
    t.push_back(enum_binding("friction.method",
                             [](auto& v) -> auto& { return v.params.friction.method; },
                             {FrictionMethod::none, FrictionMethod::iterative,
                              FrictionMethod::cundall, FrictionMethod::lsm}));
    t.push_back(integer_binding(
        "friction.iterative.max_iterations",
        [](auto& v) -> auto& { return v.params.friction.iterative.max_iterations; }));
    t.push_back(number_binding(
        "friction.cundall.ks", [](auto& v) -> auto& { return v.params.friction.cundall.ks; }));
    t.push_back(number_binding(
        "friction.cundall.c", [](auto& v) -> auto& { return v.params.friction.cundall.c; }));
    t.push_back(boolean_binding(
        "friction.cundall.enforce_dt_bound",
        [](auto& v) -> auto& { return v.run.checks.enforce_cundall_dt_bound; }));
    t.push_back(integer_binding(
        "friction.lsm.max_newton_iterations",
        [](auto& v) -> auto& { return v.params.friction.lsm.max_newton_iterations; }));
    t.push_back(integer_binding(
        "friction.lsm.max_state_iterations",
        [](auto& v) -> auto& { return v.params.friction.lsm.max_state_iterations; }));
    t.push_back(number_binding(
        "friction.lsm.slip_tolerance",
        [](auto& v) -> auto& { return v.params.friction.lsm.slip_tolerance; }));
    t.push_back(enum_binding("time.policy", [](auto& v) -> auto& { return v.params.time.policy; },
                             {DtPolicy::fixed, DtPolicy::adaptive}));
    t.push_back(number_binding(
        "time.dt", [](auto& v) -> auto& { return v.params.time.dt; }));
    t.push_back(number_binding(
        "time.duration", [](auto& v) -> auto& { return v.run.duration; }));
    t.push_back(boolean_binding(
        "time.allow_unstable_dt", [](auto& v) -> auto& { return v.run.checks.allow_unstable_dt; }));
    t.push_back(number_binding(
        "time.step_limit_margin", [](auto& v) -> auto& { return v.run.checks.step_limit_margin; }));
    t.push_back(number_binding(
        "limits.max_energy_error",
        [](auto& v) -> auto& { return v.params.limits.max_energy_error; }));
    t.push_back(number_binding(
        "limits.max_speed", [](auto& v) -> auto& { return v.params.limits.max_speed; }));
    t.push_back(number_binding(
        "time.adaptive.dt0", [](auto& v) -> auto& { return v.params.time.adaptive.dt0; }));
    t.push_back(number_binding(
        "time.adaptive.dt_min", [](auto& v) -> auto& { return v.params.time.adaptive.dt_min; }));
    t.push_back(number_binding(
        "time.adaptive.dt_max", [](auto& v) -> auto& { return v.params.time.adaptive.dt_max; }));
    t.push_back(number_binding(
        "time.adaptive.K", [](auto& v) -> auto& { return v.params.time.adaptive.K; }));
    t.push_back(number_binding(
        "time.adaptive.K_prime", [](auto& v) -> auto& { return v.params.time.adaptive.K_prime; }));
    t.push_back(number_binding(
        "time.adaptive.gamma1", [](auto& v) -> auto& { return v.params.time.adaptive.gamma1; }));
    t.push_back(number_binding(
        "time.adaptive.gamma2", [](auto& v) -> auto& { return v.params.time.adaptive.gamma2; }));
    t.push_back(enum_binding("time.adaptive.rule",
                             [](auto& v) -> auto& { return v.params.time.adaptive.rule; },
                             {DtRule::paper, DtRule::predictive}));
    t.push_back(number_binding(
        "time.adaptive.dt_stick",
        [](auto& v) -> auto& { return v.params.time.adaptive.dt_stick; }));
    t.push_back(number_binding(
        "time.adaptive.redo_fraction",
        [](auto& v) -> auto& { return v.params.time.adaptive.redo_fraction; }));
    t.push_back(number_binding(
        "time.adaptive.rise_factor",
        [](auto& v) -> auto& { return v.params.time.adaptive.rise_factor; }));
    t.push_back(number_binding(
        "time.adaptive.stick_after",
        [](auto& v) -> auto& { return v.params.time.adaptive.stick_after; }));
    t.push_back(number_binding(
        "output.sample_interval", [](auto& v) -> auto& { return v.run.output.sample_interval; }));
    t.push_back(number_binding(
        "output.event_min_drop", [](auto& v) -> auto& { return v.run.output.event_min_drop; }));
    t.push_back(number_binding(
        "output.snapshot_interval",
        [](auto& v) -> auto& { return v.run.output.snapshot_interval; }));
    t.push_back(number_binding(
        "checkpoint.every_model_time",
        [](auto& v) -> auto& { return v.run.checkpoint.every_model_time; }));
    t.push_back(number_binding(
        "checkpoint.every_wall_seconds",
        [](auto& v) -> auto& { return v.run.checkpoint.every_wall_seconds; }));
    t.push_back(integer_binding(
        "checkpoint.keep", [](auto& v) -> auto& { return v.run.checkpoint.keep; }));
    return t;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API
// ---------------------------------------------------------------------------------------------

json scenario_schema() {
    return schema_ref();
}

const std::vector<Binding>& scenario_bindings() {
    static const std::vector<Binding> table = make_bindings();
    return table;
}

ScenarioValues values_from_resolved(const json& resolved) {
    ScenarioValues p;
    for (const auto& b : scenario_bindings()) {
        const json* v = &resolved;
        for (const auto& key : split_key_path(b.path)) {
            if (!v->is_object() || !v->contains(key)) {
                v = nullptr;
                break;
            }
            v = &(*v)[key];
        }
        if (v == nullptr) throw std::invalid_argument("resolved scenario has no '" + b.path + "'");
        try {
            b.set(p, *v);
        } catch (const json::exception& e) {
            throw std::invalid_argument("resolved scenario, '" + b.path + "': " + e.what());
        }
    }
    return p;
}

ScenarioError scenario_error_at(const LoadedScenario& scenario, const std::string& key_path,
                                const std::string& message) {
    return ScenarioError(nearest_location(scenario.locations, scenario.source, key_path), key_path,
                         message);
}

namespace {

// Eq. 38: the Cundall shear spring is stable only for dt/2 < 2 c sqrt(M / (2 K_s)). Above it
// the run is refused if friction.cundall.enforce_dt_bound is set, and warned about otherwise.
void check_cundall_step(LoadedScenario& sc) {
    const Params& p = sc.params;
    if (p.friction.method != FrictionMethod::cundall) return;
    const double bound = 2.0 * cundall_max_half_step(p.friction.cundall.ks, p.friction.cundall.c);
    if (p.time.dt <= bound) return;
    const std::string msg = "time.dt = " + std::to_string(p.time.dt) +
                            " violates the Cundall stability bound (Eq. 38) dt < " +
                            std::to_string(bound) +
                            " for K_s = " + std::to_string(p.friction.cundall.ks) +
                            ", c = " + std::to_string(p.friction.cundall.c);
    if (sc.run.checks.enforce_cundall_dt_bound)
        throw scenario_error_at(sc, "time.dt", msg + " (friction.cundall.enforce_dt_bound is set)");
    sc.warnings.push_back(msg);
}

}  // namespace

// The semantic checks of a resolved document, their errors appended to `errors`. Keys whose
// value the schema refused were resolved to defaults, and the checks compare keys of one
// section with each other: an error they find in a section holding a refused key may be about
// the default, not about what the user wrote, and is left out.
void check_semantics_after(const LoadedScenario& sc, const ValidationErrors& refused,
                           std::vector<ScenarioError>& errors) {
    std::vector<ScenarioError> found;
    check_semantics(sc.resolved, sc.locations, sc.source, found);
    auto section = [](const std::string& path) { return path.substr(0, path.find_first_of(".[")); };
    auto related = [&](const std::string& a, const std::string& b) {
        return section(a) == section(b);
    };
    for (ScenarioError& e : found) {
        bool about_default = false;
        for (const ValidationError& r : refused.list)
            about_default = about_default || related(e.key_path, r.key_path);
        if (!about_default) errors.push_back(std::move(e));
    }
}

// The first error, carrying the others (at most kMaxReportedErrors in all, then a count).
ScenarioError all_errors(const std::vector<ScenarioError>& errors) {
    ScenarioError first = errors.front();
    const std::size_t shown = std::min(errors.size(), kMaxReportedErrors);
    for (std::size_t k = 1; k < shown; ++k) first.further.push_back(errors[k].what());
    if (errors.size() > shown)
        first.further.push_back(std::to_string(errors.size() - shown) +
                                " more errors not shown (the first " +
                                std::to_string(kMaxReportedErrors) + " are)");
    return first;
}

LoadedScenario load_scenario_text(const std::string& text, const std::string& display_name,
                                  const std::vector<std::string>& overrides) {
    const std::string& src = display_name;
    if (text.size() > kMaxScenarioBytes)
        throw ScenarioError(src, 0, 0, "",
                            "the scenario is " + std::to_string(text.size()) +
                                " bytes; the limit is " + std::to_string(kMaxScenarioBytes) +
                                " bytes (4 MiB)");
    if (text.empty()) throw ScenarioError(src, 0, 0, "", "the scenario is empty");
    check_text(text, src, true);
    YAML::Node root;
    try {
        if (check_single_document(text) == Documents::kNone)
            throw ScenarioError(src, 0, 0, "",
                                "the scenario is empty (it holds only comments or blank lines)");
        root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
        if (e.mark.is_null()) throw ScenarioError(src, 0, 0, "", "YAML syntax error: " + e.msg);
        throw ScenarioError(src, e.mark.line + 1, e.mark.column + 1, "",
                            "YAML syntax error: " + e.msg);
    }

    // Overrides are parsed (and their paths checked) before they are spliced, so that their
    // errors come first and name the --set.
    std::vector<Override> parsed;
    parsed.reserve(overrides.size());
    for (const auto& o : overrides) parsed.push_back(parse_override(o));
    std::deque<YAML::Node> keep;  // stable addresses for SplicedSubtree::node
    std::vector<SplicedSubtree> spliced;
    if (root.IsMap())
        for (auto& o : parsed) splice(root, o, keep, spliced);

    LoadedScenario out;
    out.source = src;
    out.text = text;
    ValidationErrors collected;
    try {
        validator().resolve(root, src, spliced, out.resolved, &out.locations, &collected);
    } catch (const ValidationError& e) {
        throw ScenarioError(e.where, e.key_path, e.message);
    }
    std::vector<ScenarioError> errors;
    for (const ValidationError& e : collected.list)
        errors.emplace_back(e.where, e.key_path, e.message);
    if (collected.complete) check_semantics_after(out, collected, errors);
    if (!errors.empty()) throw all_errors(errors);
    static_cast<ScenarioValues&>(out) = values_from_resolved(out.resolved);
    check_cundall_step(out);
    // The default friction.method is 'none' (a frictionless fault, for tests of the lattice):
    // a scenario that never says so is told, so that mu is not silently unused.
    if (!out.locations.count("friction.method") && out.params.material.mu > 0.0)
        out.warnings.push_back(
            "friction.method is not set: the fault runs without friction ('none', so "
            "material.mu = " +
            format_number(out.params.material.mu) +
            " is not used); set friction.method: lsm for the paper's intrinsic friction");
    out.sha256 = sha256_hex(out.resolved.dump());
    return out;
}

LoadedScenario load_scenario_file(const std::string& path,
                                  const std::vector<std::string>& overrides) {
    namespace fs = std::filesystem;
    auto fail = [&](const std::string& msg) { throw ScenarioError(path, 0, 0, "", msg); };
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    if (st.type() == fs::file_type::not_found) fail("cannot open the scenario file: no such file");
    if (ec) fail("cannot open the scenario file: " + ec.message());
    if (fs::is_directory(st)) fail("is a directory, not a scenario file");
    // Devices and FIFOs could block or never end; a scenario is an ordinary file.
    if (!fs::is_regular_file(st)) fail("is not a regular file");
    const std::uintmax_t size = fs::file_size(path, ec);
    if (ec) fail("cannot read the scenario file: " + ec.message());
    if (size > kMaxScenarioBytes)
        fail("the file is " + std::to_string(size) + " bytes; the limit is " +
             std::to_string(kMaxScenarioBytes) + " bytes (4 MiB)");

    std::ifstream in(path, std::ios::binary);
    if (!in) fail(std::string("cannot read the scenario file: ") + std::strerror(errno));
    // The read is bounded by the size checked above; one byte more shows a file that grew
    // meanwhile, which is refused rather than parsed half-written.
    std::string text(static_cast<std::size_t>(size) + 1, '\0');
    in.read(text.data(), static_cast<std::streamsize>(text.size()));
    if (in.bad()) fail(std::string("cannot read the scenario file: ") + std::strerror(errno));
    text.resize(static_cast<std::size_t>(in.gcount()));
    if (text.size() > size) fail("the file changed while it was being read");
    return load_scenario_text(text, path, overrides);
}

}  // namespace lsm::io
