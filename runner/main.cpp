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
#include "lsm/stepper.hpp"
#include "run.hpp"
#include "scenario.hpp"
#include "schema.hpp"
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
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{
        "lsm-runner: Lattice Solid Model with intrinsic friction (Place & Mora 1999).\n"
        "Builds the lattice a YAML scenario describes, steps it, and writes DIR/summary.json\n"
        "and DIR/timeseries.csv.\n"
        "Exit codes: 0 success, 2 invalid input, 3 numerical failure, 4 output failure,\n"
        "5 interrupted by SIGINT/SIGTERM (checkpoint written; continue with --resume)."};
    std::string scenario_path;
    std::string out_dir;
    std::vector<std::string> overrides;
    int threads = 1;
    bool quiet = false;
    bool resume = false;
    int jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    int sweep_case = -1;
    std::string emit_slurm;
    app.add_option("scenario", scenario_path, "Scenario file (YAML), see docs/SCENARIO.md")
        ->required();
    app.add_option("--out", out_dir, "Output directory (default: runs/<scenario name>)");
    app.add_option("--set", overrides,
                   "Override a scenario field, e.g. --set time.duration=500 (repeatable; the "
                   "same validation as the file)");
    app.add_option("--threads", threads,
                   "OpenMP threads for the step (results are identical "
                   "for every thread count)")
        ->check(CLI::Range(1, 256));
    app.add_flag("--quiet", quiet, "No progress output");
    app.add_flag("--resume", resume,
                 "Continue from the newest usable checkpoint in DIR/checkpoints (an older one if "
                 "the newest is damaged; a fresh run if there is none). Only fields marked "
                 "resume-safe in the schema (duration, output and checkpoint cadences) may differ");
    app.add_option("-j,--jobs", jobs,
                   "Sweeps: cases run at once as separate processes (default: the core count)")
        ->check(CLI::Range(1, 1024));
    app.add_option("--sweep-case", sweep_case,
                   "Sweeps: run only case N (what each parallel process or Slurm task does)")
        ->check(CLI::Range(0, 1000000));
    app.add_option("--emit-slurm", emit_slurm,
                   "Write a Slurm script to FILE and exit: a job array for a sweep (one case per "
                   "task), one job otherwise");
    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return kExitInvalidInput;
    }

    try {
        lsm::io::LoadedScenario sc = lsm::io::load_scenario_file(scenario_path, overrides);
        const std::string base =
            out_dir.empty() ? (std::filesystem::path("runs") / sc.params.name).string() : out_dir;
        const auto cases = lsm::io::expand_sweep(sc, overrides);
        lsm::io::RunOptions opt;
        opt.out_dir = base;
        if (sweep_case >= 0) {
            const auto q = static_cast<std::size_t>(sweep_case);
            if (q >= cases.size())
                throw lsm::io::ScenarioError(sc.source, 0, 0, "sweep",
                                             "--sweep-case " + std::to_string(sweep_case) +
                                                 ": the scenario's sweep has " +
                                                 std::to_string(cases.size()) + " cases");
            auto all = overrides;
            for (const auto& o : cases[q].overrides) all.push_back(o);
            sc = lsm::io::load_scenario_file(scenario_path, all);
            opt.out_dir = (std::filesystem::path(base) / cases[q].name).string();
            opt.sweep_case = {
                {"index", sweep_case}, {"name", cases[q].name}, {"values", cases[q].values}};
        } else if (!emit_slurm.empty()) {
            lsm::io::SweepOptions so;
            so.scenario_path = scenario_path;
            so.user_overrides = overrides;
            so.out_dir = base;
            so.threads = threads;
            lsm::io::write_slurm_script(emit_slurm, sc, cases, so);
            if (!quiet)
                std::fprintf(stderr, "lsm-runner: wrote %s (%zu cases)\n",
                             lsm::io::printable(emit_slurm).c_str(),
                             std::max<std::size_t>(1, cases.size()));
            return 0;
        } else if (!cases.empty()) {
            lsm::io::SweepOptions so;
            so.scenario_path = scenario_path;
            so.user_overrides = overrides;
            so.out_dir = base;
            so.jobs = jobs;
            so.threads = threads;
            so.quiet = quiet;
            // Signals must interrupt the wait for the cases so that they can be forwarded.
            struct sigaction sa {};
            sa.sa_handler = on_stop_signal;
            sigemptyset(&sa.sa_mask);
            sa.sa_flags = 0;
            sigaction(SIGINT, &sa, nullptr);
            sigaction(SIGTERM, &sa, nullptr);
            const int rc = lsm::io::run_sweep(sc, cases, so);
            if (!quiet)
                std::fprintf(stderr,
                             "lsm-runner: sweep of %zu cases %s; index in %s/sweep_index.json\n",
                             cases.size(), rc == 0 ? "completed" : "incomplete", base.c_str());
            return rc;
        }
        opt.threads = threads;
        opt.quiet = quiet;
        opt.resume = resume;
        std::signal(SIGINT, on_stop_signal);
        std::signal(SIGTERM, on_stop_signal);
        const auto summary = lsm::io::run_scenario(sc, opt);
        if (!quiet)
            std::fprintf(stderr,
                         "lsm-runner: %s done: %lld steps, model time %.6g; summary in %s\n",
                         sc.params.name.c_str(),
                         static_cast<long long>(summary["run"]["steps"].get<std::int64_t>()),
                         summary["run"]["model_time"].get<double>(), opt.out_dir.c_str());
        return 0;
    } catch (const lsm::io::ScenarioError& e) {
        std::cerr << "lsm-runner: error: " << lsm::io::printable(e.what()) << "\n";
        return kExitInvalidInput;
    } catch (const std::invalid_argument& e) {  // e.g. a friction method this build lacks
        std::cerr << "lsm-runner: error: " << lsm::io::printable(e.what()) << "\n";
        return kExitInvalidInput;
    } catch (const lsm::io::Interrupted& e) {
        std::cerr << "lsm-runner: " << lsm::io::printable(e.what()) << "\n";
        return kExitInterrupted;
    } catch (const lsm::NumericalFailure& e) {
        std::cerr << "lsm-runner: " << lsm::io::printable(e.what()) << "\n";
        return kExitNumerical;
    } catch (const lsm::io::OutputError& e) {
        std::cerr << "lsm-runner: output error: " << lsm::io::printable(e.what()) << "\n";
        return kExitOutput;
    } catch (const std::filesystem::filesystem_error& e) {
        std::cerr << "lsm-runner: output error: " << lsm::io::printable(e.what()) << "\n";
        return kExitOutput;
    } catch (const std::bad_alloc&) {
        std::cerr << "lsm-runner: out of memory\n";
        return kExitInternal;
    } catch (const std::exception& e) {
        std::cerr << "lsm-runner: internal error: " << lsm::io::printable(e.what()) << "\n";
        return kExitInternal;
    }
}
