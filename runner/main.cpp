// lsm-runner: run a Lattice Solid Model scenario.
//
// Exit codes (README "Exit codes"):
//   0 success, 2 invalid input (scenario or command line), 3 numerical failure,
//   4 output / I/O failure, 5 interrupted by SIGINT/SIGTERM (checkpoint written),
//   1 internal error (a bug: please report).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>

#include "files.hpp"
#include "lsm/lattice.hpp"
#include "lsm/parallel.hpp"
#include "lsm/stepper.hpp"
#include "memory.hpp"
#include "run.hpp"
#include "scenario.hpp"
#include "schema.hpp"
#include "step_limit.hpp"
#include "sweep.hpp"

namespace {
constexpr int kExitInvalidInput = 2;
constexpr int kExitNumerical = 3;
constexpr int kExitOutput = 4;
constexpr int kExitInterrupted = 5;
constexpr int kExitInternal = 1;

extern "C" void on_stop_signal(int sig) {
    lsm::io::g_stop_signal = sig;
}

// What the command line asks for.
struct Command {
    std::string scenario_path;
    std::string out_dir;
    std::vector<std::string> overrides;
    int threads = 1;
    lsm::ParallelThresholds parallel;  // lsm/parallel.hpp: speed only, never the results
    bool no_thread_tuning = false;     // keep `parallel` for the whole run (thread_tuner.hpp)
    bool quiet = false;
    bool resume = false;
    int jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    int sweep_case = -1;
    std::string emit_slurm;
    bool check = false;
    std::vector<std::string> slurm_options;
};

void describe_options(CLI::App& app, Command& c) {
    app.add_option("scenario", c.scenario_path, "Scenario file (YAML), see docs/SCENARIO.md")
        ->required();
    app.add_option("--out", c.out_dir, "Output directory (default: runs/<scenario name>)")
        ->check([](const std::string& v) {
            // An empty value (an unset shell variable, say) is not the default silently.
            return v.empty() ? std::string("an empty directory name") : std::string();
        });
    app.add_option("--set", c.overrides,
                   "Override a scenario field, e.g. --set time.duration=500 (repeatable; the "
                   "same validation as the file)");
    app.add_option("--threads", c.threads,
                   "OpenMP threads for the step (results are identical "
                   "for every thread count)")
        ->check(CLI::Range(1, 256));
    app.add_option("--parallel-min-items", c.parallel.items,
                   "Threads: loops over fewer particles or bonds than this run on one thread "
                   "(default 8192; with one thread every loop does; the same bits for any value)")
        ->check(CLI::Range(1, 1 << 30));
    app.add_option("--parallel-min-pairs", c.parallel.pairs,
                   "Threads: friction passes over fewer touching pairs than this run on one "
                   "thread (default 1024; the same bits for any value)")
        ->check(CLI::Range(1, 1 << 30));
    app.add_flag(
        "--no-thread-tuning", c.no_thread_tuning,
        "Threads: keep the thresholds above for the whole run. By default, with more "
        "than one thread, the run times steps under them and with every loop on one "
        "thread (a 256-step trial), keeps the faster for 500 steps and tries again, the kept "
        "stretch doubling up to 3,000 steps (summary: "
        "process.thread_tuning; the same bits either way). Give it when measuring a "
        "threshold");
    app.add_flag("--quiet", c.quiet, "No progress output");
    app.add_flag("--resume", c.resume,
                 "Continue from the newest usable checkpoint in DIR/checkpoints (an older one if "
                 "the newest is damaged; a fresh run if there is none). Only fields marked "
                 "resume-safe in the schema (duration, output and checkpoint cadences) may differ");
    app.add_option("-j,--jobs", c.jobs,
                   "Sweeps: cases run at once as separate processes (default: the core count)")
        ->check(CLI::Range(1, 1024));
    auto* one_case =
        app.add_option("--sweep-case", c.sweep_case,
                       "Sweeps: run only case N (what each parallel process or Slurm task does)")
            ->check(CLI::Range(0, 1000000));
    auto* slurm = app.add_option("--emit-slurm", c.emit_slurm,
                                 "Write a Slurm script to FILE and exit: a job array for a sweep "
                                 "(one case per task), one job otherwise")
                      ->excludes(one_case)
                      ->check([](const std::string& v) {
                          // (empty, the sweep itself would run instead)
                          return v.empty() ? std::string("an empty file name") : std::string();
                      });
    app.add_option("--slurm-option", c.slurm_options,
                   "With --emit-slurm: an sbatch option for the script, e.g. time=04:00:00, "
                   "partition=long, account=geo (repeatable; becomes #SBATCH --time=04:00:00)")
        ->needs(slurm);
    app.add_flag("--check", c.check,
                 "Validate the scenario and exit: prints the resolved scenario (JSON) on stdout "
                 "and the lattice, memory estimate, step limit and warnings on stderr; writes "
                 "nothing")
        ->excludes(slurm)
        ->excludes(one_case);
    app.set_version_flag("--version", std::string("lsm-runner ") + LSM_VERSION);
}

// --check: everything a run checks before it writes, and what it would build.
int check_only(const Command& c) {
    const lsm::io::LoadedScenario sc = lsm::io::load_scenario_file(c.scenario_path, c.overrides);
    const auto cases = lsm::io::expand_sweep(sc, c.overrides);
    lsm::io::check_memory(sc);
    const lsm::io::MemoryEstimate mem = lsm::io::estimate_memory(sc);
    const lsm::Simulation sim(lsm::build_two_blocks(sc.params));
    const lsm::io::StepLimitCheck limit = lsm::io::check_step_limit(sc, sim.model(), sim.state());
    std::cout << lsm::io::dump_json(sc.resolved);
    const lsm::Model& m = sim.model();
    std::fprintf(stderr,
                 "lsm-runner: %s is valid: %d particles, %zu bonds (%zu breakable), %zu sweep "
                 "case(s); memory about %.3g GB (%s allows %.3g GB); step limit 2/omega_max = "
                 "%.6g under the normal load (%.6g unloaded)\n",
                 lsm::io::printable(c.scenario_path).c_str(), m.n, m.bonds.size(),
                 m.breakable_bonds.size(), std::max<std::size_t>(1, cases.size()),
                 mem.need_bytes / 1e9, mem.limited_by.empty() ? "nothing" : mem.limited_by.c_str(),
                 mem.available_bytes / 1e9, limit.limit_loaded, limit.limit_initial);
    for (const auto* list : {&limit.warnings, &sc.warnings})
        for (const std::string& w : *list)
            std::fprintf(stderr, "lsm-runner: warning: %s\n", lsm::io::printable(w).c_str());
    return 0;
}

// Signals stop the run at its next step boundary (checkpoint written, exit 5); system calls
// they interrupt restart. A sweep's wait for its cases must be interrupted instead, so that the
// signal can be forwarded to them.
void catch_stop_signals(bool interrupt_waits) {
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = interrupt_waits ? 0 : SA_RESTART;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

lsm::io::SweepOptions sweep_options(const Command& c, const std::string& base) {
    lsm::io::SweepOptions so;
    so.scenario_path = c.scenario_path;
    so.user_overrides = c.overrides;
    so.out_dir = base;
    so.jobs = c.jobs;
    so.threads = c.threads;
    so.parallel = c.parallel;
    so.tune_threads = !c.no_thread_tuning;
    so.quiet = c.quiet;
    return so;
}

int run_one(const Command& c, const lsm::io::LoadedScenario& sc, lsm::io::RunOptions opt) {
    opt.threads = c.threads;
    opt.quiet = c.quiet;
    opt.resume = c.resume;
    opt.tune_threads = !c.no_thread_tuning;
    catch_stop_signals(/*interrupt_waits=*/false);
    const auto summary = lsm::io::run_scenario(sc, opt);
    if (!c.quiet)
        std::fprintf(stderr, "lsm-runner: %s done: %lld steps, model time %.6g; summary in %s\n",
                     sc.run.name.c_str(),
                     static_cast<long long>(summary["run"]["steps"].get<std::int64_t>()),
                     summary["run"]["model_time"].get<double>(),
                     lsm::io::printable(opt.out_dir).c_str());
    return 0;
}

// The scenario, its one case of a sweep (--sweep-case), the sweep's Slurm script, the sweep,
// or the single run.
int dispatch(const Command& c) {
    lsm::io::LoadedScenario sc = lsm::io::load_scenario_file(c.scenario_path, c.overrides);
    const std::string base =
        c.out_dir.empty() ? (std::filesystem::path("runs") / sc.run.name).string() : c.out_dir;
    const auto cases = lsm::io::expand_sweep(sc, c.overrides);
    lsm::io::RunOptions opt;
    opt.out_dir = base;
    if (c.sweep_case >= 0) {
        const auto q = static_cast<std::size_t>(c.sweep_case);
        if (q >= cases.size())
            throw lsm::io::ScenarioError(sc.source, 0, 0, "sweep",
                                         "--sweep-case " + std::to_string(c.sweep_case) +
                                             ": the scenario's sweep has " +
                                             std::to_string(cases.size()) + " cases");
        auto all = c.overrides;
        for (const auto& o : cases[q].overrides) all.push_back(o);
        sc = lsm::io::load_scenario_file(c.scenario_path, all);
        opt.out_dir = (std::filesystem::path(base) / cases[q].name).string();
        opt.sweep_case = {
            {"index", c.sweep_case}, {"name", cases[q].name}, {"values", cases[q].values}};
        catch_stop_signals(/*interrupt_waits=*/false);  // (before the parent's death can signal)
        lsm::io::watch_sweep_parent();
        return run_one(c, sc, opt);
    }
    if (!c.emit_slurm.empty()) {
        lsm::io::SweepOptions so = sweep_options(c, base);
        so.slurm_options = c.slurm_options;
        lsm::io::write_slurm_script(c.emit_slurm, sc, cases, so);
        if (!c.quiet)
            std::fprintf(stderr, "lsm-runner: wrote %s (%zu cases)\n",
                         lsm::io::printable(c.emit_slurm).c_str(),
                         std::max<std::size_t>(1, cases.size()));
        return 0;
    }
    if (cases.empty()) return run_one(c, sc, opt);
    catch_stop_signals(/*interrupt_waits=*/true);
    const int rc = lsm::io::run_sweep(sc, cases, sweep_options(c, base));
    if (!c.quiet)
        std::fprintf(stderr, "lsm-runner: sweep of %zu cases %s; index in %s/sweep_index.json\n",
                     cases.size(), rc == 0 ? "completed" : "incomplete",
                     lsm::io::printable(base).c_str());
    return rc;
}

// The exit code of a failure, with its message on stderr (README "Exit codes").
int report_failure() {
    auto say = [](const char* what, const char* message) {
        std::cerr << "lsm-runner: " << what << lsm::io::printable(message) << "\n";
    };
    try {
        throw;
    } catch (const lsm::io::ScenarioError& e) {
        say("error: ", e.what());
        for (const std::string& more : e.further) say("error: ", more.c_str());
        return kExitInvalidInput;
    } catch (const std::invalid_argument& e) {  // e.g. a friction method this build lacks
        say("error: ", e.what());
        return kExitInvalidInput;
    } catch (const lsm::io::Interrupted& e) {
        say("", e.what());
        return kExitInterrupted;
    } catch (const lsm::NumericalFailure& e) {
        say("", e.what());
        return kExitNumerical;
    } catch (const lsm::io::OutputError& e) {
        say("output error: ", e.what());
        return kExitOutput;
    } catch (const std::filesystem::filesystem_error& e) {
        say("output error: ", e.what());
        return kExitOutput;
    } catch (const std::bad_alloc&) {
        say("", "out of memory");
        return kExitInternal;
    } catch (const std::exception& e) {
        say("internal error: ", e.what());
        return kExitInternal;
    }
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "lsm-runner: Lattice Solid Model with intrinsic friction (Place & Mora 1999).\n"
        "Builds the lattice a YAML scenario describes, steps it, and writes DIR/summary.json\n"
        "and DIR/timeseries.csv.\n"
        "Exit codes: 0 success, 2 invalid input, 3 numerical failure, 4 output failure,\n"
        "5 interrupted by SIGINT/SIGTERM (checkpoint written; continue with --resume)."};
    Command command;
    describe_options(app, command);
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return kExitInvalidInput;
    }
    lsm::parallel_thresholds() = command.parallel;
    try {
        return command.check ? check_only(command) : dispatch(command);
    } catch (...) {
        return report_failure();
    }
}
