// Scenario loading: the schema agrees with lsm::Params, valid scenarios load, and every bad
// scenario fails with file:line:column, the key path and a message that names the problem.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "scenario.hpp"
#include "schema.hpp"

namespace {

namespace fs = std::filesystem;
using lsm::io::ScenarioError;
using nlohmann::json;

fs::path data_dir() {
    return fs::path(LSM_SOURCE_DIR) / "tests" / "data";
}

const lsm::io::Binding* find_binding(const std::string& path) {
    for (const auto& b : lsm::io::scenario_bindings())
        if (b.path == path) return &b;
    return nullptr;
}

bool is_required(const json& schema, const std::string& path) {
    // Only top-level keys are required today; a nested required key would need its parent.
    const auto& req = schema.value("required", json::array());
    return path.find('.') == std::string::npos &&
           std::find(req.begin(), req.end(), path) != req.end();
}

// Runs f, which must throw ScenarioError, and returns the error.
template <class F>
ScenarioError expect_scenario_error(F f) {
    try {
        f();
    } catch (const ScenarioError& e) {
        return e;
    }
    ADD_FAILURE() << "expected a ScenarioError";
    return ScenarioError("", 0, 0, "", "");
}

bool starts_with(const std::string& s, const std::string& prefix) {
    return s.compare(0, prefix.size(), prefix) == 0;
}

// ---------------------------------------------------------------------------------------------
// The schema is the contract: its defaults are the C++ defaults, and it has the annotations the
// reference page is generated from.
// ---------------------------------------------------------------------------------------------

TEST(ScenarioSchema, DefaultsMatchParams) {
    const json schema = lsm::io::scenario_schema();
    const std::vector<std::string> leaves = lsm::io::schema_leaf_paths(schema);
    ASSERT_FALSE(leaves.empty());

    // Every schema leaf has a binding (to Params or RunSettings), unless the schema says it has
    // none (x-params: false).
    std::set<std::string> leaf_set(leaves.begin(), leaves.end());
    for (const auto& path : leaves) {
        const json* s = lsm::io::schema_at(schema, path);
        ASSERT_NE(s, nullptr) << path;
        const bool to_params = s->value("x-params", true);
        if (to_params)
            EXPECT_NE(find_binding(path), nullptr) << "schema leaf without a binding: " << path;
        else
            EXPECT_EQ(find_binding(path), nullptr) << "x-params: false leaf is bound: " << path;
    }
    // Every binding is a schema leaf, and their defaults agree.
    for (const auto& b : lsm::io::scenario_bindings()) {
        SCOPED_TRACE(b.path);
        ASSERT_TRUE(leaf_set.count(b.path)) << "binding without a schema leaf: " << b.path;
        const json* s = lsm::io::schema_at(schema, b.path);
        if (is_required(schema, b.path)) {
            // Required keys (name) have no schema default; the C++ default is a placeholder.
            EXPECT_FALSE(s->contains("default"));
            continue;
        }
        ASSERT_TRUE(s->contains("default"));
        EXPECT_EQ((*s)["default"], b.cpp_default());
        if (!b.enum_values.empty()) {
            const json& e = s->contains("enum") ? (*s)["enum"] : json();
            EXPECT_EQ(e, json(b.enum_values)) << "schema enum differs from the C++ enumerators";
        }
    }
}

TEST(ScenarioSchema, EveryFieldIsDocumented) {
    const json schema = lsm::io::scenario_schema();
    const std::string text = schema.dump();
    EXPECT_EQ(text.find(")LSMSCHEMA\""), std::string::npos);

    std::vector<std::string> resume_safe;
    // Walk every property, leaf or section.
    std::vector<std::pair<std::string, const json*>> todo = {{"", &schema}};
    while (!todo.empty()) {
        auto [path, s] = todo.back();
        todo.pop_back();
        SCOPED_TRACE(path.empty() ? "<root>" : path);
        EXPECT_TRUE(s->contains("description"));
        if (s->value("x-resume-safe", false)) resume_safe.push_back(path);
        if (s->value("type", "") == "object") {
            EXPECT_EQ(s->value("additionalProperties", true), false);
            for (const auto& item : (*s)["properties"].items())
                todo.emplace_back(path.empty() ? item.key() : path + "." + item.key(),
                                  &item.value());
            continue;
        }
        if (!is_required(schema, path)) {
            EXPECT_TRUE(s->contains("default"));
        }
        // Numbers carry a unit (anyOf today is r_break: a number or "unbreakable").
        const std::string t = s->value("type", s->contains("anyOf") ? "anyOf" : "");
        if (t == "number" || t == "integer" || t == "anyOf") {
            EXPECT_TRUE(s->contains("x-unit"));
        }
    }
    std::sort(resume_safe.begin(), resume_safe.end());
    // Fields that only shape outputs or extend the run; everything else must match on resume.
    EXPECT_EQ(resume_safe,
              (std::vector<std::string>{
                  "checkpoint.every_model_time", "checkpoint.every_wall_seconds", "checkpoint.keep",
                  "output.event_min_drop", "output.sample_interval", "output.snapshot_interval",
                  "sweep.mode", "sweep.over", "time.duration"}));
}

// Each default, written back as a --set value, passes the validator: the defaults are valid.
TEST(ScenarioSchema, DefaultsAreValid) {
    const json schema = lsm::io::scenario_schema();
    for (const auto& path : lsm::io::schema_leaf_paths(schema)) {
        const json* s = lsm::io::schema_at(schema, path);
        if (!s->contains("default")) continue;
        SCOPED_TRACE(path);
        const std::string value = (*s)["default"].dump();  // JSON is valid flow YAML
        EXPECT_NO_THROW(lsm::io::load_scenario_text("name: x\n", "defaults", {path + "=" + value}));
    }
}

TEST(ScenarioSchema, ValidatorRefusesUnsupportedKeywords) {
    const json s = json::parse(R"({"type": "object", "additionalProperties": false,
        "properties": {"a": {"type": "number", "multipleOf": 2}}})");
    EXPECT_THROW(lsm::io::SchemaValidator v(s), std::logic_error);
    const json open = json::parse(R"({"type": "object", "properties": {}})");
    EXPECT_THROW(lsm::io::SchemaValidator v(open), std::logic_error);
}

// ---------------------------------------------------------------------------------------------
// Loading
// ---------------------------------------------------------------------------------------------

TEST(ScenarioLoad, MinimalGivesDefaultParams) {
    const auto s = lsm::io::load_scenario_text("name: x\n", "minimal.yaml");
    EXPECT_EQ(s.run.name, "x");
    EXPECT_EQ(s.source, "minimal.yaml");
    EXPECT_EQ(s.text, "name: x\n");
    EXPECT_EQ(s.resolved["description"], "");
    for (const auto& b : lsm::io::scenario_bindings()) {
        if (b.path == "name") continue;
        EXPECT_EQ(b.get(s), b.cpp_default()) << b.path;
    }
    // Defaults are stored with their schema type: 300 is a double, 64 an integer.
    EXPECT_TRUE(s.resolved["loading"]["sigma_n_mpa"].is_number_float());
    EXPECT_TRUE(s.resolved["geometry"]["nx"].is_number_integer());
    EXPECT_EQ(s.sha256.size(), 64u);
    EXPECT_EQ(s.sha256.find_first_not_of("0123456789abcdef"), std::string::npos);
}

TEST(ScenarioLoad, FullScenarioRoundTrips) {
    const fs::path p = data_dir() / "good_scenarios" / "full.yaml";
    const auto s = lsm::io::load_scenario_file(p.string());
    const lsm::Params& q = s.params;
    EXPECT_EQ(s.run.name, "full-E1.variant_2");
    EXPECT_EQ(q.geometry.nx, 128);
    EXPECT_EQ(q.geometry.block_rows, 16);
    EXPECT_EQ(q.material.mu, 0.42);
    EXPECT_EQ(q.material.viscosity, 0.01);
    EXPECT_EQ(q.material.r_break.block, 1.5);
    EXPECT_EQ(q.loading.sigma_n_mpa, 150.0);
    EXPECT_EQ(q.loading.rho_kg_m3, 2700.0);
    EXPECT_EQ(q.loading.vp_km_s, 6.0);
    EXPECT_EQ(q.loading.plate_speed_vp, 0.001);
    EXPECT_EQ(q.loading.mode, lsm::LoadMode::symmetric);
    EXPECT_EQ(q.friction.method, lsm::FrictionMethod::lsm);
    EXPECT_EQ(q.time.policy, lsm::DtPolicy::fixed);
    EXPECT_EQ(q.time.dt, 0.05);
    EXPECT_EQ(s.run.duration, 500.0);
    EXPECT_EQ(s.run.output.sample_interval, 2.5);
    EXPECT_EQ(s.resolved["description"], "every field set to a non-default value");
    // Resolved -> Params and RunSettings -> resolved is the identity on every bound leaf.
    const lsm::io::ScenarioValues again = lsm::io::values_from_resolved(s.resolved);
    for (const auto& b : lsm::io::scenario_bindings()) EXPECT_EQ(b.get(again), b.get(s)) << b.path;
    // Where keys were written is recorded, e.g. for errors the core raises later.
    ASSERT_TRUE(s.locations.count("friction.method"));
    const auto e = lsm::io::scenario_error_at(s, "friction.method", "not implemented yet");
    EXPECT_EQ(e.key_path, "friction.method");
    EXPECT_EQ(e.line, s.locations.at("friction.method").line);
    EXPECT_TRUE(starts_with(e.what(), p.string() + ":")) << e.what();
}

TEST(ScenarioLoad, EveryGoodScenarioLoads) {
    int n = 0;
    for (const auto& entry : fs::directory_iterator(data_dir() / "good_scenarios")) {
        if (entry.path().extension() != ".yaml") continue;
        ++n;
        EXPECT_NO_THROW(lsm::io::load_scenario_file(entry.path().string())) << entry.path();
    }
    EXPECT_GE(n, 2);
}

// Every scenario the repository ships loads (scenarios/*.yaml).
TEST(ScenarioLoad, EveryShippedScenarioLoads) {
    int n = 0;
    for (const auto& entry : fs::directory_iterator(fs::path(LSM_SOURCE_DIR) / "scenarios")) {
        if (entry.path().extension() != ".yaml") continue;
        ++n;
        EXPECT_NO_THROW(lsm::io::load_scenario_file(entry.path().string())) << entry.path();
    }
    EXPECT_GE(n, 7);  // flat_fault, gouge, ..., velocity_steps, slide_hold_slide
}

// loading.schedule: segments in order, a key left out is absent (kInherit) both in Params and in
// the resolved form, and a negative speed is accepted inside a schedule only.
TEST(ScenarioLoad, ScheduleBindsSegmentsInOrder) {
    const auto s = lsm::io::load_scenario_text(
        "name: x\nloading:\n  schedule_ramp: 5\n  schedule:\n"
        "    - {duration: 100}\n    - {duration: 50, plate_speed_vp: -0.0024}\n"
        "    - {duration: 1000, plate_speed_vp: 0, sigma_n_mpa: 150}\n",
        "t");
    const auto& g = s.params.loading.schedule;
    ASSERT_EQ(g.size(), 3u);
    EXPECT_EQ(g[0].duration, 100.0);
    EXPECT_TRUE(std::isnan(g[0].plate_speed_vp));
    EXPECT_EQ(g[1].plate_speed_vp, -0.0024);
    EXPECT_TRUE(std::isnan(g[1].sigma_n_mpa));
    EXPECT_EQ(g[2].plate_speed_vp, 0.0);
    EXPECT_EQ(g[2].sigma_n_mpa, 150.0);
    EXPECT_EQ(s.params.loading.schedule_ramp, 5.0);
    EXPECT_FALSE(s.resolved["loading"]["schedule"][0].contains("plate_speed_vp"));
    const lsm::io::ScenarioValues again = lsm::io::values_from_resolved(s.resolved);
    for (const auto& b : lsm::io::scenario_bindings()) EXPECT_EQ(b.get(again), b.get(s)) << b.path;
    // The segment's values as the core sees them (params.hpp, load_at).
    EXPECT_EQ(lsm::load_at(s.params.loading, 200.0).plate_speed_vp, 0.0);
    EXPECT_EQ(lsm::load_at(s.params.loading, 200.0).sigma_n_mpa, 150.0);
    EXPECT_EQ(lsm::load_at(s.params.loading, 120.0).sigma_n_mpa, 300.0);  // the default
}

TEST(ScenarioLoad, UnbreakableIsInfinity) {
    const auto s = lsm::io::load_scenario_text(
        "name: x\nmaterial:\n  r_break:\n    block: unbreakable\n", "t");
    EXPECT_TRUE(std::isinf(s.params.material.r_break.block));
    EXPECT_EQ(s.resolved["material"]["r_break"]["block"], "unbreakable");
    EXPECT_EQ(lsm::io::values_from_resolved(s.resolved).params.material.r_break.block,
              lsm::kUnbreakable);
}

TEST(ScenarioLoad, StringFieldsTakeAnyScalar) {
    // YAML would read these as a number and a boolean; the schema says string, so they are text.
    const auto s = lsm::io::load_scenario_text("name: 123\ndescription: yes\n", "t");
    EXPECT_EQ(s.run.name, "123");
    EXPECT_EQ(s.resolved["description"], "yes");
}

TEST(ScenarioLoad, NumbersInEveryDecimalForm) {
    const auto s = lsm::io::load_scenario_text(
        "name: x\nmaterial: {mu: .5, viscosity: 1e-2}\ngeometry: {nx: +8, block_rows: 007}\n"
        "loading: {sigma_n_mpa: 25, rho_kg_m3: 2.7E3, vp_km_s: 6.}\n",
        "t");
    EXPECT_EQ(s.params.material.mu, 0.5);
    EXPECT_EQ(s.params.material.viscosity, 0.01);
    EXPECT_EQ(s.params.geometry.nx, 8);
    EXPECT_EQ(s.params.loading.sigma_n_mpa, 25.0);
    EXPECT_EQ(s.params.geometry.block_rows, 7);
    EXPECT_EQ(s.params.loading.rho_kg_m3, 2700.0);
    EXPECT_EQ(s.params.loading.vp_km_s, 6.0);
}

TEST(ScenarioLoad, HashIsCanonical) {
    const auto a = lsm::io::load_scenario_text("name: x\n", "a");
    // Same content in another layout, with defaults spelt out: same resolved document.
    const auto b = lsm::io::load_scenario_text(
        "# a comment\r\nmaterial: {mu: 0.80, viscosity: 64e-3}\r\nname: 'x'\r\n", "b");
    EXPECT_EQ(a.resolved, b.resolved);
    EXPECT_EQ(a.sha256, b.sha256);
    const auto c = lsm::io::load_scenario_text("name: y\n", "c");
    EXPECT_NE(a.sha256, c.sha256);
}

TEST(ScenarioLoad, ByteOrderMarkIsAccepted) {
    EXPECT_EQ(lsm::io::load_scenario_text("\xEF\xBB\xBFname: x\n", "bom").run.name, "x");
}

TEST(ScenarioLoad, ParticleLimitIsInclusive) {
    // 4096 * 2 * 2048 = 16,777,216 exactly.
    EXPECT_NO_THROW(
        lsm::io::load_scenario_text("name: x\ngeometry: {nx: 4096, block_rows: 2048}\n", "t"));
    const auto e = expect_scenario_error([] {
        lsm::io::load_scenario_text("name: x\ngeometry: {nx: 4096, block_rows: 2049}\n", "t");
    });
    EXPECT_EQ(e.key_path, "geometry");
    EXPECT_NE(e.message.find("16785408 particles"), std::string::npos) << e.what();
}

TEST(ScenarioLoad, NullValueIsReportedAtItsKey) {
    const auto e = expect_scenario_error(
        [] { lsm::io::load_scenario_text("name: x\nmaterial:\n  mu:\n", "t"); });
    EXPECT_STREQ(e.what(),
                 "t:3:3: material.mu: expected a number >= 0 and <= 10, got an empty "
                 "value (null)");
}

// ---------------------------------------------------------------------------------------------
// --set overrides
// ---------------------------------------------------------------------------------------------

TEST(ScenarioSet, OverridesAValue) {
    const auto base = lsm::io::load_scenario_text("name: x\nmaterial:\n  mu: 0.3\n", "t");
    const auto s =
        lsm::io::load_scenario_text("name: x\nmaterial:\n  mu: 0.3\n", "t", {"material.mu=0.5"});
    EXPECT_EQ(s.params.material.mu, 0.5);
    EXPECT_EQ(s.resolved["material"]["mu"], 0.5);
    EXPECT_NE(s.sha256, base.sha256);
    EXPECT_EQ(s.locations.at("material.mu").source, "--set material.mu=0.5");
}

TEST(ScenarioSet, CreatesMissingSectionsAndRequiredKeys) {
    const auto s =
        lsm::io::load_scenario_text("geometry: {nx: 16}\n", "t",
                                    {"name=from-cli", "material.r_break.block=unbreakable",
                                     "time.dt=0.05", "geometry.block_rows=8"});
    EXPECT_EQ(s.run.name, "from-cli");
    EXPECT_TRUE(std::isinf(s.params.material.r_break.block));
    EXPECT_EQ(s.params.time.dt, 0.05);
    EXPECT_EQ(s.params.geometry.nx, 16);
    EXPECT_EQ(s.params.geometry.block_rows, 8);
    EXPECT_EQ(s.params.material.mu, 0.8);  // the rest of a created section is defaulted
}

TEST(ScenarioSet, LaterOverrideWins) {
    const auto s =
        lsm::io::load_scenario_text("name: x\n", "t", {"material.mu=0.1", "material.mu=0.2"});
    EXPECT_EQ(s.params.material.mu, 0.2);
}

TEST(ScenarioSet, DoesNotChangeAliasesOfTheReplacedValue) {
    const auto s = lsm::io::load_scenario_text(
        "name: x\nmaterial:\n  mu: &v 0.3\n  viscosity: *v\n", "t", {"material.mu=0.5"});
    EXPECT_EQ(s.params.material.mu, 0.5);
    EXPECT_EQ(s.params.material.viscosity, 0.3);
}

TEST(ScenarioSet, BadValueNamesTheOverride) {
    const auto e = expect_scenario_error(
        [] { lsm::io::load_scenario_text("name: x\n", "t", {"material.mu=abc"}); });
    EXPECT_EQ(e.file, "--set material.mu=abc");
    EXPECT_EQ(e.line, 1);
    EXPECT_EQ(e.column, 13);  // where "abc" starts in "material.mu=abc"
    EXPECT_EQ(e.key_path, "material.mu");
    EXPECT_STREQ(e.what(),
                 "--set material.mu=abc:1:13: material.mu: expected a number, got "
                 "'abc'");
}

TEST(ScenarioSet, UnknownKeySuggestsNearest) {
    const auto e = expect_scenario_error(
        [] { lsm::io::load_scenario_text("name: x\n", "t", {"material.mux=1"}); });
    EXPECT_EQ(e.key_path, "material.mux");
    EXPECT_EQ(e.column, 10);
    EXPECT_NE(std::string(e.what()).find("did you mean 'mu'?"), std::string::npos) << e.what();
    EXPECT_TRUE(starts_with(e.what(), "--set material.mux=1:1:10: material.mux:")) << e.what();
}

TEST(ScenarioSet, MalformedOverrides) {
    struct Case {
        std::string set, expect_start, expect_text;
    };
    const std::vector<Case> cases = {
        {"material.mu", "--set material.mu:1:1:", "expected key.path=value"},
        {"material..mu=1", "--set material..mu=1:1:10: material:", "empty key"},
        {"material.mu.x=1", "--set material.mu.x=1:1:13: material.mu.x:", "takes a value"},
        {"material=3", "--set material=3:1:10: material:", "expected a map, got the number 3"},
        {"material.mu=", "--set material.mu=:1:13: material.mu:", "empty value (null)"},
        {"material.mu=[1,", "--set material.mu=[1,:1:", "YAML syntax error"},
        {"geometry.nx=64.5", "--set geometry.nx=64.5:1:13: geometry.nx:", "must be an integer"},
        {"bogus=1", "--set bogus=1:1:1: bogus:", "known keys here"},
        {"dt=0.1", "--set dt=0.1:1:1: dt:", "did you mean 'time.dt'?"},
        {"name=a/b", "--set name=a/b:1:6: name:", "does not match the pattern"},
        {"material.m\xffu=1", "--set material.m\xffu=1:1:11:", "invalid UTF-8"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.set);
        const auto e =
            expect_scenario_error([&] { lsm::io::load_scenario_text("name: x\n", "t", {c.set}); });
        EXPECT_TRUE(starts_with(e.what(), c.expect_start)) << e.what();
        EXPECT_NE(std::string(e.what()).find(c.expect_text), std::string::npos) << e.what();
    }
}

// ---------------------------------------------------------------------------------------------
// Files that cannot be scenarios (tested in code, not as data files)
// ---------------------------------------------------------------------------------------------

class TempDir : public ::testing::Test {
  protected:
    void SetUp() override {
        dir_ = fs::temp_directory_path() / ("lsm_test_scenario_" + std::to_string(::getpid()));
        fs::create_directories(dir_);
    }
    void TearDown() override {
        std::error_code ec;
        fs::permissions(dir_ / "unreadable.yaml", fs::perms::owner_all, ec);
        fs::remove_all(dir_, ec);
    }
    fs::path dir_;
};

TEST_F(TempDir, MissingFile) {
    const std::string p = (dir_ / "nope.yaml").string();
    const auto e = expect_scenario_error([&] { lsm::io::load_scenario_file(p); });
    EXPECT_EQ(std::string(e.what()), p + ":0:0: cannot open the scenario file: no such file");
}

TEST_F(TempDir, DirectoryInsteadOfFile) {
    const auto e = expect_scenario_error([&] { lsm::io::load_scenario_file(dir_.string()); });
    EXPECT_TRUE(starts_with(e.what(), dir_.string() + ":0:0:")) << e.what();
    EXPECT_NE(e.message.find("is a directory"), std::string::npos);
}

TEST_F(TempDir, DeviceIsNotARegularFile) {
    const auto e = expect_scenario_error([] { lsm::io::load_scenario_file("/dev/zero"); });
    EXPECT_EQ(std::string(e.what()), "/dev/zero:0:0: is not a regular file");
}

TEST_F(TempDir, EmptyFile) {
    const fs::path p = dir_ / "empty.yaml";
    std::ofstream(p).close();
    const auto e = expect_scenario_error([&] { lsm::io::load_scenario_file(p.string()); });
    EXPECT_EQ(std::string(e.what()), p.string() + ":0:0: the scenario is empty");
}

TEST_F(TempDir, TooLargeFile) {
    const fs::path p = dir_ / "big.yaml";
    {
        std::ofstream out(p, std::ios::binary);
        out << "name: x\ndescription: \"";
        out << std::string(lsm::io::kMaxScenarioBytes, 'a') << "\"\n";
    }
    const auto e = expect_scenario_error([&] { lsm::io::load_scenario_file(p.string()); });
    EXPECT_TRUE(starts_with(e.what(), p.string() + ":0:0:")) << e.what();
    EXPECT_NE(e.message.find("4 MiB"), std::string::npos) << e.what();
    // The same limit applies to text handed over directly.
    const std::string big(lsm::io::kMaxScenarioBytes + 1, ' ');
    EXPECT_THROW(lsm::io::load_scenario_text(big, "t"), ScenarioError);
}

TEST_F(TempDir, UnreadableFile) {
    const fs::path p = dir_ / "unreadable.yaml";
    std::ofstream(p) << "name: x\n";
    fs::permissions(p, fs::perms::none);
    auto refused = [&] {
        try {
            lsm::io::load_scenario_file(p.string());
        } catch (const ScenarioError& e) {
            return starts_with(e.what(), p.string() + ":0:0: cannot read the scenario file: ");
        }
        return false;
    };
    if (::geteuid() != 0) {
        EXPECT_TRUE(refused());
        return;
    }
    // root reads any file, so try as 'nobody' in a forked child (the default "fast" death
    // test style forks without re-running SetUp, so the parent's TearDown cleans up).
    EXPECT_EXIT(
        {
            if (::setgid(65534) != 0 || ::setuid(65534) != 0) std::_Exit(2);
            std::_Exit(refused() ? 0 : 1);
        },
        ::testing::ExitedWithCode(0), "");
}

// ---------------------------------------------------------------------------------------------
// Data-driven bad scenarios. Each file starts with comment lines
//   # expect: <substring of the message>
//   # at: <line>:<column>      (or "# at: none" for 0:0)
//   # key: <key path>          (optional; where a key applies)
// ---------------------------------------------------------------------------------------------

struct BadCase {
    fs::path path;
    std::string expect, at, key;
};

BadCase read_header(const fs::path& p) {
    BadCase c{p, "", "", ""};
    std::ifstream in(p, std::ios::binary);
    std::string line;
    while (std::getline(in, line) && starts_with(line, "#")) {
        auto field = [&](const std::string& name, std::string& out) {
            const std::string tag = "# " + name + ": ";
            if (starts_with(line, tag)) out = line.substr(tag.size());
        };
        field("expect", c.expect);
        field("at", c.at);
        field("key", c.key);
    }
    return c;
}

TEST(BadScenarios, EachFailsWhereAndHowItSays) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(data_dir() / "bad_scenarios"))
        if (entry.path().extension() == ".yaml") files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    EXPECT_GE(files.size(), 25u);
    for (const auto& p : files) {
        const BadCase c = read_header(p);
        SCOPED_TRACE(p.filename().string());
        ASSERT_FALSE(c.expect.empty()) << "no '# expect:' line";
        ASSERT_FALSE(c.at.empty()) << "no '# at:' line";
        const std::string at = c.at == "none" ? "0:0" : c.at;
        try {
            lsm::io::load_scenario_file(p.string());
            ADD_FAILURE() << "loaded without error";
        } catch (const ScenarioError& e) {
            const std::string what = e.what();
            EXPECT_TRUE(starts_with(what, p.string() + ":" + at + ":")) << what;
            EXPECT_NE(what.find(c.expect), std::string::npos) << what;
            if (!c.key.empty()) {
                EXPECT_EQ(e.key_path, c.key) << what;
                EXPECT_NE(what.find(": " + c.key + ": "), std::string::npos) << what;
            }
        }
    }
}

// All errors of a scenario at once: two the schema finds (an unknown key, a value out of range)
// and one the semantic checks find (a step above the vibration limit), each with its own
// file:line:column and key path, in the order of the file; what() is the first alone, as
// when it was the only one reported.
TEST(BadScenarios, ThreeErrorsAreReportedTogether) {
    const fs::path p = data_dir() / "bad_scenarios" / "three_errors.yaml";
    const std::string f = p.string();
    try {
        lsm::io::load_scenario_file(f);
        FAIL() << "loaded without error";
    } catch (const ScenarioError& e) {
        EXPECT_EQ(std::string(e.what()),
                  f + ":9:3: material.mux: unknown key 'mux'; did you mean 'mu'?");
        ASSERT_EQ(e.further.size(), 2u);
        EXPECT_EQ(e.further[0], f + ":11:16: loading.sigma_n_mpa: must be > 0, got -300");
        EXPECT_TRUE(starts_with(e.further[1], f + ":13:7: time.dt: must be < 2/sqrt(6)"))
            << e.further[1];
    }
}

// At most kMaxReportedErrors are listed, then how many more there were.
TEST(BadScenarios, ReportedErrorsAreBounded) {
    std::string text = "name: x\nmaterial:\n";
    const std::size_t n = lsm::io::kMaxReportedErrors + 6;
    for (std::size_t k = 0; k < n; ++k) text += "  unknown_" + std::to_string(k) + ": 1\n";
    try {
        lsm::io::load_scenario_text(text, "many.yaml");
        FAIL() << "loaded without error";
    } catch (const ScenarioError& e) {
        EXPECT_TRUE(starts_with(e.what(), "many.yaml:3:3: material.unknown_0: unknown key"))
            << e.what();
        ASSERT_EQ(e.further.size(), lsm::io::kMaxReportedErrors);  // 19 errors and the count
        EXPECT_TRUE(starts_with(e.further[0], "many.yaml:4:3: material.unknown_1: "))
            << e.further[0];
        EXPECT_EQ(e.further.back(), "6 more errors not shown (the first 20 are)");
    }
}

// A refused value is resolved to its default so the walk goes on; the semantic checks then
// say nothing in its section (here: dt_min refused, its default 0.04 would exceed the given
// dt_max 0.01 and put dt0 out of [dt_min, dt_max]: errors about a value never written).
TEST(BadScenarios, NoSecondErrorAboutADefaultStandingInForARefusedValue) {
    try {
        lsm::io::load_scenario_text(
            "name: x\ntime:\n  policy: adaptive\n  adaptive: {dt_min: -1, dt_max: 0.01, dt0: "
            "0.01}\n",
            "d.yaml");
        FAIL() << "loaded without error";
    } catch (const ScenarioError& e) {
        EXPECT_EQ(e.key_path, "time.adaptive.dt_min") << e.what();
        EXPECT_TRUE(e.further.empty()) << e.further.front();
    }
}

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

TEST(SchemaHelpers, EditDistanceAndSuggestions) {
    EXPECT_EQ(lsm::io::edit_distance("", ""), 0u);
    EXPECT_EQ(lsm::io::edit_distance("mu", "mux"), 1u);
    EXPECT_EQ(lsm::io::edit_distance("kitten", "sitting"), 3u);
    const std::vector<std::string> keys = {"mu", "r_break", "viscosity"};
    EXPECT_EQ(lsm::io::nearest_name("viscosty", keys), "viscosity");
    EXPECT_EQ(lsm::io::nearest_name("mux", keys), "mu");
    EXPECT_EQ(lsm::io::nearest_name("colour", keys), "");
    EXPECT_EQ(lsm::io::nearest_name("x", keys), "");  // one letter: any key is "close"
}

// Validates {s: text} against a one-string schema with `pattern`.
bool matches(const std::string& pattern, const std::string& text) {
    const json schema = {{"type", "object"},
                         {"additionalProperties", false},
                         {"properties", {{"s", {{"type", "string"}, {"pattern", pattern}}}}}};
    const lsm::io::SchemaValidator v(schema);
    YAML::Node doc(YAML::NodeType::Map);
    doc["s"] = text;
    json out;
    try {
        v.resolve(doc, "t", {}, out);
        return true;
    } catch (const lsm::io::ValidationError&) {
        return false;
    }
}

TEST(SchemaHelpers, PatternSubset) {
    EXPECT_TRUE(matches("^[A-Za-z0-9_.-]+$", "run-1.a_b"));
    EXPECT_FALSE(matches("^[A-Za-z0-9_.-]+$", "runs/e1"));
    EXPECT_FALSE(matches("^[A-Za-z0-9_.-]+$", ""));
    EXPECT_TRUE(matches("b+c", "aabbbcd"));  // unanchored: matches anywhere
    EXPECT_FALSE(matches("^b+c", "abc"));
    EXPECT_TRUE(matches("^\\d{2,3}$", "123"));
    EXPECT_FALSE(matches("^\\d{2,3}$", "1234"));
    EXPECT_TRUE(matches("^a.c?$", "ab"));
    EXPECT_TRUE(matches("^[^/]*$", "no slash"));
    EXPECT_FALSE(matches("^[^/]*$", "a/b"));
    EXPECT_TRUE(matches("^[]a]+$", "]a]"));
    // Groups and alternation are not implemented: such a schema is refused, not misread.
    const json bad = {{"type", "object"},
                      {"additionalProperties", false},
                      {"properties", {{"s", {{"type", "string"}, {"pattern", "^(a|b)$"}}}}}};
    EXPECT_THROW(lsm::io::SchemaValidator v(bad), std::logic_error);
}

TEST(SchemaHelpers, PathsAndNumbers) {
    EXPECT_EQ(lsm::io::split_key_path("a.b.c"), (std::vector<std::string>{"a", "b", "c"}));
    EXPECT_EQ(lsm::io::split_key_path("a..b"), (std::vector<std::string>{"a", "", "b"}));
    const json schema = lsm::io::scenario_schema();
    ASSERT_NE(lsm::io::schema_at(schema, "material.r_break.block"), nullptr);
    EXPECT_EQ(lsm::io::schema_at(schema, "material.nope"), nullptr);
    EXPECT_EQ(lsm::io::format_number(0.1), "0.1");
    EXPECT_EQ(lsm::io::format_number(300.0), "300");
}

}  // namespace

// Inputs the fuzzer (tools/fuzz.sh) once found a problem with: each must now load or be
// refused with a ScenarioError, promptly (CTest's timeout catches a hang).
TEST(FuzzRegressions, EachLoadsOrIsRefused) {
    namespace fs = std::filesystem;
    const fs::path dir = fs::path(LSM_SOURCE_DIR) / "tests" / "data" / "fuzz_regressions";
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
        std::ifstream in(e.path(), std::ios::binary);
        const std::string text((std::istreambuf_iterator<char>(in)),
                               std::istreambuf_iterator<char>());
        SCOPED_TRACE(e.path().filename().string());
        try {
            (void)lsm::io::load_scenario_text(text, e.path().filename().string());
        } catch (const lsm::io::ScenarioError&) {
        }
        ++n;
    }
    EXPECT_GE(n, 1);
}
