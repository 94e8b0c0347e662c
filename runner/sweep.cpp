#include "sweep.hpp"

#include <spawn.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string_view>

#include "files.hpp"
#include "output_dir.hpp"
#include "run.hpp"

extern char** environ;

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

// A YAML double-quoted scalar: the override text is parsed as YAML, and a string value must
// come back as the same string ("a: b" is not a map, "'q'" keeps its quotes).
std::string yaml_quoted(const std::string& text) {
    std::string out = "\"";
    for (const char ch : text) {
        const auto c = static_cast<unsigned char>(ch);
        if (ch == '"' || ch == '\\') {
            out += '\\';
            out += ch;
        } else if (c < 0x20 || c == 0x7f) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\x%02x", c);
            out += buf;
        } else {
            out += ch;
        }
    }
    return out + "\"";
}

// The override text of a swept value, parsed back by the loader exactly as --set is.
std::string value_text(const nlohmann::json& v) {
    if (v.is_string()) return yaml_quoted(v.get<std::string>());
    if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
    if (v.is_number_integer()) return std::to_string(v.get<long long>());
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", v.get<double>());
    return buf;
}

}  // namespace

std::vector<SweepCase> expand_sweep(const LoadedScenario& sc,
                                    const std::vector<std::string>& user_overrides) {
    std::vector<SweepCase> cases;
    const nlohmann::json& sw = sc.resolved.at("sweep");
    const nlohmann::json& over = sw.at("over");
    if (over.empty()) return cases;
    std::vector<std::pair<std::string, std::vector<nlohmann::json>>> axes;
    for (std::size_t k = 0; k < over.size(); ++k) {
        const nlohmann::json& e = over[k];
        const std::string where = "sweep.over[" + std::to_string(k) + "]";
        // Defaults fill both: 'values' is [] and 'range.count' 0 unless given.
        const bool has_values = e.contains("values") && !e["values"].empty();
        const bool has_range = e.contains("range") && e["range"].value("count", 0) > 0;
        if (has_values == has_range)
            throw scenario_error_at(sc, "sweep.over",
                                    where + " needs exactly one of 'values' and 'range'");
        const std::string key = e["key"].get<std::string>();
        // A key swept twice: each case would take the last axis's value, and the first axis's
        // values would never run.
        for (std::size_t j = 0; j < axes.size(); ++j)
            if (axes[j].first == key)
                throw scenario_error_at(sc, where + ".key",
                                        "'" + key + "' is already swept by sweep.over[" +
                                            std::to_string(j) +
                                            "]: give each key once (its values in one list)");
        std::vector<nlohmann::json> vals;
        if (has_values) {
            for (const auto& v : e["values"]) vals.push_back(v);
        } else {
            const double a = e["range"]["from"].get<double>(), b = e["range"]["to"].get<double>();
            const int n = e["range"]["count"].get<int>();
            if (!std::isfinite(b - a))
                throw scenario_error_at(sc, where + ".range",
                                        "the range from " + format_number(a) + " to " +
                                            format_number(b) +
                                            " spans more than a double holds: its values "
                                            "cannot be computed");
            for (int q = 0; q < n; ++q) vals.push_back(n == 1 ? a : a + (b - a) * q / (n - 1));
        }
        axes.emplace_back(key, std::move(vals));
    }
    std::vector<std::vector<std::size_t>> picks;
    if (sw.at("mode") == "zip") {
        const std::size_t n = axes[0].second.size();
        for (const auto& a : axes)
            if (a.second.size() != n)
                throw scenario_error_at(sc, "sweep.over",
                                        "zip mode needs lists of equal length; '" + a.first +
                                            "' has " + std::to_string(a.second.size()) + ", '" +
                                            axes[0].first + "' " + std::to_string(n));
        for (std::size_t q = 0; q < n; ++q)
            picks.push_back(std::vector<std::size_t>(axes.size(), q));
    } else {
        // The product is checked factor by factor: 5 axes of 8192 values overflowed a
        // 64-bit count to 0 cases, and the sweep ran once, unswept.
        constexpr std::size_t kMaxCases = 100000;
        std::size_t total = 1;
        for (const auto& a : axes) {
            if (a.second.empty() || total > kMaxCases / a.second.size())
                throw scenario_error_at(sc, "sweep.over",
                                        a.second.empty()
                                            ? "'" + a.first + "' has no values"
                                            : "the sweep has more than " +
                                                  std::to_string(kMaxCases) + " cases (the limit)");
            total *= a.second.size();
        }
        for (std::size_t q = 0; q < total; ++q) {  // first axis varies slowest
            std::vector<std::size_t> idx(axes.size());
            std::size_t r = q;
            for (std::size_t a = axes.size(); a-- > 0;) {
                idx[a] = r % axes[a].second.size();
                r /= axes[a].second.size();
            }
            picks.push_back(idx);
        }
    }
    for (std::size_t q = 0; q < picks.size(); ++q) {
        SweepCase c;
        char name[32];
        std::snprintf(name, sizeof name, "case_%03zu", q);
        c.name = name;
        c.values = nlohmann::json::object();
        for (std::size_t a = 0; a < axes.size(); ++a) {
            const nlohmann::json& v = axes[a].second[picks[q][a]];
            c.overrides.push_back(axes[a].first + "=" + value_text(v));
            c.values[axes[a].first] = v;
        }
        cases.push_back(std::move(c));
    }
    // Validate every case now, with the same messages as --set, before anything runs; its
    // resolved document (the command line's --set included) is what its results belong to.
    for (std::size_t q = 0; q < cases.size(); ++q) {
        std::vector<std::string> all = user_overrides;
        for (const auto& o : cases[q].overrides) all.push_back(o);
        try {
            cases[q].sha256 = load_scenario_text(sc.text, sc.source, all).sha256;
        } catch (const ScenarioError& e) {
            // Located at the swept value the error is about (the axis whose key is the error's
            // key or contains it), not at the case's made-up --set text; an error of no axis
            // (of the case as a whole, or of the command line's --set) keeps its own place.
            for (std::size_t a = 0; a < axes.size(); ++a) {
                const std::string& key = axes[a].first;
                const bool about = e.key_path == key || e.key_path.rfind(key + ".", 0) == 0 ||
                                   key.rfind(e.key_path + ".", 0) == 0;
                if (!about) continue;
                const std::string where = "sweep.over[" + std::to_string(a) + "]";
                const nlohmann::json& entry = over[a];
                const bool listed = entry.contains("values") && !entry["values"].empty();
                // (an unknown key is the entry's key's fault, not its value's)
                const bool key_unknown = e.message.rfind("unknown key", 0) == 0;
                const std::string at = key_unknown ? where + ".key"
                                       : listed
                                           ? where + ".values[" + std::to_string(picks[q][a]) + "]"
                                           : where + ".range";
                throw scenario_error_at(sc, at,
                                        "sweep " + cases[q].name + ", " + key + " = " +
                                            axes[a].second[picks[q][a]].dump() + ": " + e.key_path +
                                            ": " + e.message);
            }
            throw ScenarioError(e.file, e.line, e.column, e.key_path,
                                "sweep " + cases[q].name + ": " + e.message);
        }
    }
    return cases;
}

namespace {

// The command line's thread options, as each case's lsm-runner takes them.
std::vector<std::string> thread_args(const SweepOptions& o) {
    std::vector<std::string> a = {"--parallel-min-items", std::to_string(o.parallel.items),
                                  "--parallel-min-pairs", std::to_string(o.parallel.pairs)};
    if (!o.tune_threads) a.emplace_back("--no-thread-tuning");
    return a;
}

std::vector<std::string> case_args(const std::string& exe, const SweepOptions& o,
                                   std::size_t index) {
    std::vector<std::string> a = {exe,
                                  o.scenario_path,
                                  "--out",
                                  o.out_dir,
                                  "--sweep-case",
                                  std::to_string(index),
                                  "--resume",
                                  "--quiet",
                                  "--threads",
                                  std::to_string(o.threads)};
    for (const std::string& t : thread_args(o)) a.push_back(t);
    for (const auto& s : o.user_overrides) {
        a.push_back("--set");
        a.push_back(s);
    }
    return a;
}

void write_index(const LoadedScenario& sc, const std::vector<SweepCase>& cases,
                 const SweepOptions& o, const std::vector<std::string>& status) {
    nlohmann::json idx;
    idx["format"] = "lsm-sweep-index/1";
    idx["scenario"] = sc.run.name;
    idx["scenario_sha256"] = sc.sha256;
    idx["mode"] = sc.resolved["sweep"]["mode"];
    idx["cases"] = nlohmann::json::array();
    for (std::size_t q = 0; q < cases.size(); ++q)
        idx["cases"].push_back({{"index", q},
                                {"name", cases[q].name},
                                {"dir", cases[q].name},
                                {"values", cases[q].values},
                                {"sha256", cases[q].sha256},  // its summary's scenario.sha256
                                {"status", status[q]}});
    write_file_atomic((fs::path(o.out_dir) / "sweep_index.json").string(), dump_json(idx));
}

}  // namespace

void watch_sweep_parent() {
    const char* v = std::getenv(kSweepParentVariable);
    if (v == nullptr) return;
    char* end = nullptr;
    const long parent = std::strtol(v, &end, 10);
    if (end == v || *end != '\0' || parent <= 1) return;
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    // Gone already (between the spawn and the prctl): the same signal, now.
    if (::getppid() != static_cast<pid_t>(parent)) ::raise(SIGTERM);
}

int run_sweep(const LoadedScenario& sc, const std::vector<SweepCase>& cases,
              const SweepOptions& o) {
    // The sweep's directory is locked for the sweep's life, as a run's is: a second sweep there
    // would take whichever cases the first had not started yet, and the index would be one
    // sweep's while some cases held the other's results.
    const OutputDir dir(o.out_dir, o.quiet);
    const std::string exe = fs::read_symlink("/proc/self/exe").string();
    // The cases learn whose they are (kSweepParentVariable): they stop, with a checkpoint, if
    // this process dies without forwarding a signal (SIGKILL), instead of running on unowned.
    std::vector<std::string> env_strings;
    for (char** e = environ; *e; ++e)
        if (std::string_view(*e).rfind(std::string(kSweepParentVariable) + "=", 0) != 0)
            env_strings.emplace_back(*e);
    env_strings.push_back(std::string(kSweepParentVariable) + "=" + std::to_string(::getpid()));
    std::vector<char*> envp;
    for (auto& e : env_strings) envp.push_back(e.data());
    envp.push_back(nullptr);
    std::vector<std::string> status(cases.size(), "pending");
    std::vector<std::size_t> todo;
    for (std::size_t q = 0; q < cases.size(); ++q) {
        // Done only if the summary there is of this very case (a changed --set or swept value
        // makes another scenario: it is run, and resume decides whether it may continue).
        if (completed_run_of((fs::path(o.out_dir) / cases[q].name).string(), cases[q].sha256))
            status[q] = "completed";
        else
            todo.push_back(q);
    }
    write_index(sc, cases, o, status);
    std::map<pid_t, std::size_t> running;
    int first_failure = 0;
    std::size_t next = 0;
    while (next < todo.size() || !running.empty()) {
        while (next < todo.size() && static_cast<int>(running.size()) < o.jobs && !g_stop_signal) {
            const std::size_t q = todo[next++];
            auto args = case_args(exe, o, q);
            std::vector<char*> argv;
            for (auto& s : args) argv.push_back(s.data());
            argv.push_back(nullptr);
            pid_t pid = 0;
            if (posix_spawn(&pid, exe.c_str(), nullptr, nullptr, argv.data(), envp.data()) != 0)
                throw OutputError("cannot start a sweep case process");
            running[pid] = q;
            status[q] = "running";
            if (!o.quiet)
                std::fprintf(stderr, "lsm-runner: sweep %s started\n", cases[q].name.c_str());
        }
        if (g_stop_signal && next < todo.size()) next = todo.size();  // start no more
        int ws = 0;
        const pid_t pid = ::waitpid(-1, &ws, 0);
        if (pid < 0) {
            if (errno == EINTR) {
                for (const auto& r : running)
                    ::kill(r.first, SIGTERM);  // each checkpoints and stops
                continue;
            }
            break;
        }
        const auto it = running.find(pid);
        if (it == running.end()) continue;
        const std::size_t q = it->second;
        running.erase(it);
        const int code = WIFEXITED(ws) ? WEXITSTATUS(ws) : 128 + WTERMSIG(ws);
        status[q] = code == 0 ? "completed" : "exit " + std::to_string(code);
        if (code != 0 && first_failure == 0) first_failure = code;
        if (!o.quiet)
            std::fprintf(stderr, "lsm-runner: sweep %s %s\n", cases[q].name.c_str(),
                         status[q].c_str());
        write_index(sc, cases, o, status);
    }
    write_index(sc, cases, o, status);
    if (g_stop_signal && first_failure == 0) first_failure = 5;
    return first_failure;
}

namespace {

// One word for bash, whatever it holds: single quotes, each ' written as '\''.
std::string shell_quoted(const std::string& text) {
    std::string out = "'";
    for (const char ch : text) {
        if (ch == '\'')
            out += "'\\''";
        else
            out += ch;
    }
    return out + "'";
}

}  // namespace

void write_slurm_script(const std::string& path, const LoadedScenario& sc,
                        const std::vector<SweepCase>& cases, const SweepOptions& o) {
    // Written by rename over its name: anything there but a regular file (a device node, a
    // symbolic link, a FIFO) would be replaced, not written to.
    std::error_code ec;
    const fs::file_status st = fs::symlink_status(path, ec);
    if (st.type() != fs::file_type::not_found && st.type() != fs::file_type::regular)
        throw OutputError("--emit-slurm " + printable(path) +
                          " exists and is not a regular file: refusing to replace it");
    const std::string exe = fs::read_symlink("/proc/self/exe").string();
    const std::string out = fs::absolute(o.out_dir).string();
    // sbatch reads its #SBATCH lines itself, without the shell's quoting: a path there must be
    // one plain word.
    if (out.find_first_of(" \t\n\r\"'\\$`%") != std::string::npos ||
        std::any_of(out.begin(), out.end(),
                    [](char c) { return static_cast<unsigned char>(c) < 0x20 || c == 0x7f; }))
        throw ScenarioError("--out " + o.out_dir, 0, 0, "",
                            "--emit-slurm: the output directory's path must not hold blanks, "
                            "quotes, '\\', '$', '`', '%' or control characters (Slurm's "
                            "#SBATCH --output line cannot carry them); choose another --out");
    // The job's output file goes there, and Slurm opens it before the script runs.
    fs::create_directories(out, ec);
    if (ec) throw OutputError("cannot create " + out + ": " + ec.message());
    const bool array = !cases.empty();
    std::string s = "#!/bin/bash\n";
    s += array ? "# Slurm job array for the sweep of " + sc.run.name + " (" +
                     std::to_string(cases.size()) +
                     " cases): one case per array task, in the layout of lsm-runner's own "
                     "sweep\n# (case_NNN under the output directory). Re-submitting resumes "
                     "unfinished cases.\n"
               : "# Slurm job for the scenario " + sc.run.name +
                     ". Re-submitting (or a requeue) resumes it from its newest checkpoint.\n";
    s += "#SBATCH --job-name=lsm-" + sc.run.name + "\n";
    if (array) s += "#SBATCH --array=0-" + std::to_string(cases.size() - 1) + "\n";
    s += "#SBATCH --cpus-per-task=" + std::to_string(o.threads) + "\n";
    for (const std::string& opt : o.slurm_options) {
        // One sbatch option per line, read by sbatch without a shell: a plain name and value.
        const std::size_t eq = opt.find('=');
        const std::string name = opt.substr(0, eq);
        // (an inner '-' only: "--time=1" would be written as "----time=1")
        const bool name_ok =
            !name.empty() && name.front() != '-' && name.back() != '-' &&
            name.find_first_not_of("abcdefghijklmnopqrstuvwxyz-") == std::string::npos;
        const bool value_ok =
            eq != std::string::npos && eq + 1 < opt.size() &&
            std::all_of(opt.begin() + static_cast<std::ptrdiff_t>(eq) + 1, opt.end(), [](char c) {
                return std::isalnum(static_cast<unsigned char>(c)) ||
                       std::string_view("-_.:,+@/").find(c) != std::string_view::npos;
            });
        if (!name_ok || !value_ok)
            throw ScenarioError("--slurm-option " + opt, 0, 0, "",
                                "expected name=value with a lower-case option name (without the "
                                "leading dashes) and a value of letters, digits and -_.:,+@/ "
                                "(e.g. time=04:00:00)");
        if (name == "array" || name == "output" || name == "cpus-per-task" || name == "job-name")
            throw ScenarioError("--slurm-option " + opt, 0, 0, "",
                                "--" + name + " is set by lsm-runner itself");
        s += "#SBATCH --" + opt + "\n";
    }
    s += "#SBATCH --output=" + out + (array ? "/slurm-%A_%a.out\n" : "/slurm-%j.out\n");
    s += "set -euo pipefail\n";
    std::string cmd = "srun " + shell_quoted(exe) + " " +
                      shell_quoted(fs::absolute(o.scenario_path).string()) + " --out " +
                      shell_quoted(out);
    // A completed case is recognised by lsm-runner itself (--resume of a run whose summary
    // belongs to this very scenario does nothing).
    if (array) cmd += " --sweep-case \"${SLURM_ARRAY_TASK_ID}\"";
    cmd += " --resume --quiet --threads " + std::to_string(o.threads);
    for (const std::string& t : thread_args(o)) cmd += " " + t;
    for (const auto& u : o.user_overrides) cmd += " --set " + shell_quoted(u);
    s += cmd + "\n";
    write_file_atomic(path, s);
    ::chmod(path.c_str(), 0755);
    // The index the analysis reads, as lsm-runner's own sweep writes it (statuses are the
    // scheduler's to know; each case's summary records what it ran).
    if (array) write_index(sc, cases, o, std::vector<std::string>(cases.size(), "submitted"));
}

}  // namespace lsm::io
