#include "run.hpp"

#include <fcntl.h>
#include <omp.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <limits>
#include <sstream>
#include <vector>

#include "checkpoint.hpp"
#include "events.hpp"
#include "lsm/digest.hpp"
#include "lsm/stepper.hpp"
#include "schema.hpp"
#include "summary.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

nlohmann::json null_if_nonfinite(double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

nlohmann::json friction_summary(const Model& m, const FrictionCounters& c) {
    const double solves = static_cast<double>(c.solves);
    nlohmann::json j = {
        {"method", to_string(m.params.friction.method)},
        {"solves", c.solves},
        {"pair_solves", c.pair_solves},
        {"largest_system", c.largest_system},
        // System size: pairs per solve, and contacts per particle (each pair touches two).
        {"pairs_per_solve_mean", solves > 0 ? static_cast<double>(c.pair_solves) / solves : 0.0},
        {"contacts_per_particle_mean",
         solves > 0 ? 2.0 * static_cast<double>(c.pair_solves) / solves / m.n : 0.0},
        {"unconverged_solves", c.unconverged},
        {"max_slip_residual", c.max_slip_residual},
        {"pairs_static_or_stopping", c.static_pairs},
        {"pairs_dynamic_or_starting", c.sliding_pairs},
        {"pairs_bouncing", c.bouncing_pairs},
    };
    switch (m.params.friction.method) {
        case FrictionMethod::lsm:
            j["newton_iterations_mean"] =
                solves > 0 ? static_cast<double>(c.newton_iterations) / solves : 0.0;
            j["newton_iterations_max"] = c.newton_max;
            j["state_iterations"] = c.state_iterations;
            j["max_kkt_residual"] = c.max_kkt_residual;
            j["primal_active_set_rescues"] = c.primal_rescues;
            j["projected_gauss_seidel_rescues"] = c.pgs_rescues;
            // LDL' (CHOLMOD) for every Newton system; LU with pivoting (KLU) only where D was
            // not safely positive.
            j["factorizations"] = {{"ldl", c.factorizations},
                                   {"ldl_row_updates", c.factor_updates},
                                   {"klu_fallback", c.klu_factorizations}};
            // The Newton systems split into the components of their free pairs.
            j["components"] = {
                {"factored_dense", c.component_factorizations_dense},
                {"factored_sparse", c.component_factorizations_sparse},
                {"reused", c.components_reused},
                {"largest", c.largest_component},
                {"size_histogram", std::vector<std::int64_t>(std::begin(c.component_sizes),
                                                             std::end(c.component_sizes))}};
            break;
        case FrictionMethod::iterative:
            j["iterations_mean"] = solves > 0 ? static_cast<double>(c.iterations) / solves : 0.0;
            j["state_oscillations"] = c.oscillations;
            break;
        case FrictionMethod::cundall:
            j["ks"] = m.params.friction.cundall.ks;
            j["dt_bound_eq38"] = 2.0 * cundall_max_half_step(m.params.friction.cundall.ks,
                                                             m.params.friction.cundall.c, m.mass);
            j["dt_bound_violations"] = c.cundall_dt_violations;
            break;
        case FrictionMethod::none:
            break;
    }
    return j;
}

// The gouge as built: grains by shape, and the particles they hold.
nlohmann::json gouge_summary(const Model& m) {
    static const char* names[kGrainShapes] = {"triangle", "diamond", "hexagon", "elongated_hexagon",
                                              "single"};
    std::int64_t count[kGrainShapes] = {};
    for (const Grain& g : m.grains) ++count[static_cast<int>(g.shape)];
    std::int64_t particles = 0;
    nlohmann::json shapes = nlohmann::json::object();
    for (int k = 0; k < kGrainShapes; ++k) {
        const int size = grain_size(static_cast<GrainShape>(k));
        shapes[names[k]] = {{"grains", count[k]}, {"particles_each", size}};
        particles += count[k] * size;
    }
    return {{"rows", m.params.geometry.gouge.rows},
            {"grains", m.grains.size()},
            {"particles", particles},
            {"shapes", shapes}};
}

nlohmann::json make_summary(const LoadedScenario& sc, const Simulation& sim, double wall,
                            int threads, const RunProgress& prog) {
    const double final_error = sim.observables().energy_error;
    const Model& m = sim.model();
    const State& s = sim.state();
    const Ledger& L = s.ledger;
    const Params& p = m.params;
    nlohmann::json j;
    j["format"] = "lsm-summary/1";
    j["scenario"] = {{"name", p.name}, {"sha256", sc.sha256}, {"source", sc.source}};
    j["model"] = {
        {"particles", m.n},
        {"nx", m.nx},
        {"rows", m.nrows},
        {"bonds", m.bonds.size()},
        {"breakable_bonds", m.breakable_bonds.size()},
        {"normal_force", m.normal_force},
        {"sigma_n_mpa", p.loading.sigma_n_mpa},
        {"plate_speed", m.plate_speed},
        {"normal_load_mode", to_string(p.loading.mode)},
        {"mu", m.mu},
        {"viscosity", m.viscosity},
        {"friction_method", to_string(p.friction.method)},
        {"gouge", gouge_summary(m)},
        {"fault_amplitude", p.geometry.fault.amplitude},
        {"geometry_seed", p.geometry.seed},
    };
    const DtRecord& dr = s.dt;
    nlohmann::json hist = nlohmann::json::array();
    for (int b = 0; b < DtRecord::kBins; ++b)
        hist.push_back({{"dt_from", std::pow(10.0, -2.0 + 2.0 * b / DtRecord::kBins)},
                        {"dt_to", std::pow(10.0, -2.0 + 2.0 * (b + 1) / DtRecord::kBins)},
                        {"model_time", dr.histogram[b]}});
    j["dt"] = {{"policy", to_string(p.time.policy)},
               {"initial", p.time.dt},
               {"min", dr.min},
               {"mean", s.step > 0 ? s.time / static_cast<double>(s.step) : 0.0},
               {"max", dr.max},
               {"redone_steps", dr.redone},
               {"max_precision_factor", dr.max_precision_factor},
               {"time_histogram", hist}};
    if (p.time.policy == DtPolicy::adaptive) {
        const AdaptiveParams& a = p.time.adaptive;
        j["dt"]["adaptive"] = {{"dt0", a.dt0},      {"dt_min", a.dt_min},   {"dt_max", a.dt_max},
                               {"K", a.K},          {"K_prime", a.K_prime}, {"gamma1", a.gamma1},
                               {"gamma2", a.gamma2}};
    }
    const double steps = static_cast<double>(s.step);
    j["run"] = {
        {"status", "completed"},
        {"steps", s.step},
        {"model_time", s.time},
        {"wall_seconds", wall},
        {"particle_steps_per_second", wall > 0 ? steps * m.n / wall : 0.0},
        {"threads", threads},
        {"code_version", LSM_VERSION},
        {"resumed_from_step", prog.resumed_from_step},
        {"resumes", prog.resumes},
    };
    const double W = L.W_ext();
    j["energy"] = {
        {"max_error", L.max_energy_error()},
        {"final_error", final_error},
        {"E0", L.E0},
        {"E_ke", sim.observables().E_ke},
        {"E_p", sim.observables().E_p},
        {"E_f", L.E_f},
        {"E_v", L.E_v},
        {"E_h", L.E_h},
        {"W_H", L.W_H},
        {"W_top", L.W_top},
        {"W_bottom", L.W_bottom},
        {"W_ext", W},
        // Share of the horizontal plate work dissipated by the artificial viscosity (SPEC §1:
        // a block dragged at V feels nu V per particle; reported, not hidden).
        {"viscous_share_of_W_H", L.W_H != 0.0 ? L.E_v / L.W_H : 0.0},
    };
    const double eps_h =
        (L.E_h - L.E_h_neg) != 0.0 ? std::abs(L.E_h_neg / (L.E_h - L.E_h_neg)) : 0.0;
    j["heat"] = {{"E_h", L.E_h}, {"E_h_neg", L.E_h_neg}, {"eps_h", eps_h}, {"E_th", L.E_th}};
    const double mean =
        L.mu_f_weight > 0 ? L.mu_f_sum / L.mu_f_weight : std::numeric_limits<double>::quiet_NaN();
    const double var = L.mu_f_weight > 0 ? L.mu_f_sq_sum / L.mu_f_weight - mean * mean
                                         : std::numeric_limits<double>::quiet_NaN();
    j["mu_f"] = {{"mean", null_if_nonfinite(mean)},
                 {"std", null_if_nonfinite(var >= 0 ? std::sqrt(var) : 0.0)},
                 {"min", null_if_nonfinite(L.mu_f_min)},
                 {"max", null_if_nonfinite(L.mu_f_max)},
                 {"loaded_time", L.mu_f_weight}};
    j["friction"] = friction_summary(m, s.friction);
    // What this invocation did (differs between an interrupted-and-resumed run and one that
    // never stopped, like the wall time).
    j["process"] = {{"wall_seconds", wall},
                    {"symbolic_analyses", sim.friction_solver().pattern_analyses()},
                    {"candidate_list_builds", sim.workspace().candidate_builds},
                    // Share of this invocation's wall time spent solving friction (the paper:
                    // up to 40 % in gouge runs).
                    {"friction_seconds", sim.workspace().friction_seconds},
                    {"friction_share", wall > 0 ? sim.workspace().friction_seconds / wall : 0.0}};

    std::vector<SeriesPoint> series;
    const Series& S = prog.series;
    series.reserve(S.size());
    const auto &t = S.column("t"), &mu = S.column("mu_f"), &eh = S.column("E_h"),
               &eth = S.column("E_th"), &eke = S.column("E_ke"), &vm = S.column("vmax"),
               &pn = S.column("plate_normal"), &slip = S.column("fault_slip");
    for (std::size_t q = 0; q < S.size(); ++q)
        series.push_back(
            {t[q], mu[q], eh[q], eth[q], eke[q], vm[q], slip[q], pn[q] > 0.5 * m.normal_force});
    const auto events = detect_slip_events(series, p.output.event_min_drop);
    const HeatFriction hf = heat_friction(series, events, m.mu);
    j["heat"]["mu_h"] = hf.mu_h;
    j["heat"]["mu_h_window"] = {hf.t0, hf.t1};
    j["heat"]["mu_h_cycles"] = hf.cycles;
    nlohmann::json ev = nlohmann::json::array();
    double drop_sum = 0.0, drop_max = 0.0;
    for (const SlipEvent& e : events) {
        drop_sum += e.drop();
        drop_max = std::max(drop_max, e.drop());
        if (ev.size() < 1000)
            ev.push_back({{"t_start", e.t_start},
                          {"t_end", e.t_end},
                          {"mu_peak", e.mu_peak},
                          {"mu_trough", e.mu_trough},
                          {"stress_drop", e.drop()},
                          {"stress_drop_mpa", e.drop() * p.loading.sigma_n_mpa},
                          {"duration", e.duration()},
                          {"slip", e.slip},
                          {"heat", e.heat},
                          {"radiated", e.radiated},
                          {"kinetic_max", e.kinetic_max},
                          {"vmax", e.vmax}});
    }
    // Size distribution of the events: counts of stress drops in bins of a quarter decade
    // from min_drop up (the paper's "broad distribution of event sizes", Fig. 14).
    nlohmann::json size_bins = nlohmann::json::array();
    const double min_drop = p.output.event_min_drop;
    if (!events.empty() && min_drop > 0.0) {
        auto bin_of = [&](double drop) {  // drops >= min_drop: bins 0, 1, ...
            return std::max(0, static_cast<int>(std::floor(4.0 * std::log10(drop / min_drop))));
        };
        std::vector<std::int64_t> counts(static_cast<std::size_t>(bin_of(drop_max)) + 1, 0);
        for (const SlipEvent& e : events)
            ++counts[static_cast<std::size_t>(bin_of(e.drop()))];  // drop <= drop_max
        for (std::size_t b = 0; b < counts.size(); ++b) {
            const double from = min_drop * std::pow(10.0, 0.25 * static_cast<double>(b));
            size_bins.push_back({{"drop_from", from},
                                 {"drop_to", from * std::pow(10.0, 0.25)},
                                 {"count", counts[b]}});
        }
    }
    const double n_ev = static_cast<double>(events.size());
    j["events"] = {
        {"count", events.size()},
        {"min_drop", p.output.event_min_drop},
        {"stress_drop_mean", events.empty() ? 0.0 : drop_sum / n_ev},
        {"stress_drop_max", drop_max},
        {"size_distribution", size_bins},
        {"recurrence_mean",
         events.size() >= 2 ? (events.back().t_start - events.front().t_start) / (n_ev - 1) : 0.0},
        {"list", ev},
    };
    // Bonds by class (inside blocks, inside grains, between grains, gouge-block): how many the
    // lattice has, how many may break, how many did.
    static const char* class_names[kBondClasses] = {"block", "grain", "between_grains",
                                                    "gouge_block"};
    std::int64_t total[kBondClasses] = {}, broken[kBondClasses] = {};
    for (std::size_t b = 0; b < m.bonds.size(); ++b) {
        ++total[m.bonds[b].break_class];
        if (s.bond_broken[b]) ++broken[m.bonds[b].break_class];
    }
    nlohmann::json by_class = nlohmann::json::object();
    for (int c = 0; c < kBondClasses; ++c) {
        const double rb = m.r_break_of_class[static_cast<std::size_t>(c)];
        by_class[class_names[c]] = {
            {"bonds", total[c]},
            {"broken", broken[c]},
            {"r_break", rb == kUnbonded ? nlohmann::json("unbonded")
                                        : (std::isinf(rb) ? nlohmann::json("unbreakable")
                                                          : nlohmann::json(rb))}};
    }
    j["bonds"] = {{"broken", L.bonds_broken}, {"by_class", by_class}};
    j["contacts"] = {{"final", sim.observables().contacts}};
    j["state_digest"] = state_digest(s);
    return j;
}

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

// Exclusive lock on the output directory for the life of the run: a second runner pointed
// at the same directory refuses instead of interleaving files.
struct DirLock {
    int fd = -1;
    explicit DirLock(const fs::path& dir) {
        const fs::path p = dir / ".lsm-runner.lock";
        fd = ::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
        if (fd < 0) throw OutputError("cannot create lock file " + p.string());
        if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
            ::close(fd);
            throw OutputError("another lsm-runner is using " + dir.string());
        }
    }
    ~DirLock() {
        if (fd >= 0) ::close(fd);
    }
    DirLock(const DirLock&) = delete;
    DirLock& operator=(const DirLock&) = delete;
};

}  // namespace

volatile std::sig_atomic_t g_stop_signal = 0;

nlohmann::json run_scenario(const LoadedScenario& sc, const RunOptions& opt) {
    const Params& p = sc.params;
    omp_set_num_threads(opt.threads);

    std::error_code ec;
    fs::create_directories(opt.out_dir, ec);
    if (ec || !fs::is_directory(opt.out_dir))
        throw OutputError("cannot create output directory " + opt.out_dir + ": " +
                          (ec ? ec.message() : "exists and is not a directory"));
    if (::access(opt.out_dir.c_str(), W_OK) != 0)
        throw OutputError("output directory " + opt.out_dir + " is not writable");
    const fs::path out(opt.out_dir);
    DirLock lock(out);
    const std::string summary_path = (out / "summary.json").string();
    // A stale summary from an earlier run must not survive a run that fails.
    fs::remove(summary_path, ec);
    const fs::path ckdir = out / "checkpoints";

    Simulation sim(build_two_blocks(p));
    RunProgress prog;
    if (p.friction.method == FrictionMethod::cundall) {
        // Eq. 38: the shear spring is stable only for dt/2 < 2 c sqrt(M / (2 K_s)).
        const double bound =
            2.0 * cundall_max_half_step(p.friction.cundall.ks, p.friction.cundall.c);
        if (p.time.dt > bound) {
            const std::string msg = "time.dt = " + std::to_string(p.time.dt) +
                                    " violates the Cundall stability bound (Eq. 38) dt < " +
                                    std::to_string(bound) +
                                    " for K_s = " + std::to_string(p.friction.cundall.ks) +
                                    ", c = " + std::to_string(p.friction.cundall.c);
            if (p.friction.cundall.enforce_dt_bound)
                throw scenario_error_at(sc, "time.dt",
                                        msg + " (friction.cundall.enforce_dt_bound is set)");
            prog.warnings.push_back(msg);
            if (!opt.quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", msg.c_str());
        }
    }

    if (opt.resume) {
        const auto found = list_checkpoints(ckdir);
        if (found.empty()) {
            if (!opt.quiet)
                std::fprintf(stderr, "lsm-runner: no checkpoint in %s: starting a fresh run\n",
                             ckdir.c_str());
        } else {
            bool loaded = false;
            for (auto it = found.rbegin(); it != found.rend() && !loaded; ++it) {
                CheckpointData c;
                try {
                    c = read_checkpoint(it->string());
                } catch (const CheckpointError& e) {
                    std::fprintf(
                        stderr, "lsm-runner: checkpoint %s is unusable (%s); trying an older one\n",
                        it->c_str(), e.what());
                    continue;
                }
                // Matching bytes and digests do not make the State this model's (a program
                // defect, or a file put together by hand): refused like a damaged file.
                if (const std::string why = state_mismatch(sim.model(), c.state); !why.empty()) {
                    std::fprintf(stderr,
                                 "lsm-runner: checkpoint %s is unusable (its State does not fit "
                                 "the model: %s); trying an older one\n",
                                 it->c_str(), why.c_str());
                    continue;
                }
                const auto diff = unsafe_differences(c.resolved, sc.resolved);
                if (!diff.empty()) {
                    std::string list;
                    for (const auto& d : diff) {
                        if (!list.empty()) list.append(", ");
                        list.append(d);
                    }
                    throw ScenarioError(
                        sc.source, 0, 0, diff.front(),
                        "the scenario differs from the one checkpoint " + it->string() +
                            " was written for, in fields that may not change on resume: " + list);
                }
                sim.set_state(std::move(c.state));
                sim.restore_observables(c.observables);
                prog = std::move(c.progress);
                prog.resumes += 1;
                prog.resumed_from_step = sim.state().step;
                loaded = true;
                if (!opt.quiet)
                    std::fprintf(stderr, "lsm-runner: resuming from %s (step %lld, t = %.6g)\n",
                                 it->c_str(), static_cast<long long>(sim.state().step),
                                 sim.state().time);
            }
            if (!loaded) throw OutputError("no usable checkpoint in " + ckdir.string());
        }
    }

    fs::create_directories(ckdir, ec);
    auto checkpoint = [&] {
        const fs::path path = ckdir / checkpoint_name(sim.state().step);
        write_checkpoint(path.string(), sim.state(), sim.observables(), prog, sc.text, sc.resolved,
                         sc.sha256);
        auto all = list_checkpoints(ckdir);
        while (static_cast<int>(all.size()) > p.checkpoint.keep) {  // newest complete one kept
            fs::remove(all.front(), ec);
            fs::remove(checksum_path(all.front().string()), ec);
            all.erase(all.begin());
        }
    };

    const double duration = p.time.duration;
    // Snapshots on their own cadence, after the step; numbered by the multiple of the
    // interval they stand for, so a resumed run continues the numbering.
    const double snap_dt = p.output.snapshot_interval;
    double next_snap = snap_dt > 0 ? std::ceil(sim.state().time / snap_dt) * snap_dt
                                   : std::numeric_limits<double>::infinity();
    if (sim.state().step > 0 && next_snap <= sim.state().time) next_snap += snap_dt;
    auto snapshot = [&] {
        char name[64];
        std::snprintf(name, sizeof name, "snap_%09lld.h5",
                      static_cast<long long>(std::llround(next_snap / snap_dt)));
        fs::create_directories(out / "snapshots", ec);
        write_snapshot((out / "snapshots" / name).string(), sim.model(), sim.state());
        write_xdmf_index(out.string());
        while (next_snap <= sim.state().time + 1e-6 * p.time.dt) next_snap += snap_dt;
    };
    if (snap_dt > 0 && sim.state().step == 0) snapshot();
    const double ck_dt = p.checkpoint.every_model_time;
    double next_ck_time = ck_dt > 0 ? (std::floor(sim.state().time / ck_dt) + 1.0) * ck_dt
                                    : std::numeric_limits<double>::infinity();
    const bool tty = !opt.quiet && ::isatty(STDERR_FILENO);
    const auto t0 = std::chrono::steady_clock::now();
    auto last_report = t0, last_ck_wall = t0;
    const std::int64_t step0 = sim.state().step;
    // Stop at the step boundary nearest the duration (the time is a sum of steps: round-off).
    // With the Eq. 38 check above and below, the step used is the one the State announces.
    while (sim.state().time + 0.5 * sim.state().dt.next < duration) {
        sim.step();
        if (sim.observables().time + 1e-6 * p.time.dt >= prog.next_sample) {
            prog.series.append(sim);
            prog.next_sample += p.output.sample_interval;
        }
        // Cadences compare with a tolerance of 1e-6 dt: model time is a sum of steps.
        const double slack = 1e-6 * p.time.dt;
        if (sim.state().time + slack >= next_snap) snapshot();
        const auto now = std::chrono::steady_clock::now();
        const bool wall_due = p.checkpoint.every_wall_seconds > 0 &&
                              std::chrono::duration<double>(now - last_ck_wall).count() >=
                                  p.checkpoint.every_wall_seconds;
        if (sim.state().time + slack >= next_ck_time || wall_due || g_stop_signal) {
            checkpoint();
            last_ck_wall = now;
            while (next_ck_time <= sim.state().time + slack) next_ck_time += ck_dt;
            if (g_stop_signal)
                throw Interrupted("interrupted by signal " + std::to_string(g_stop_signal) +
                                  " at step " + std::to_string(sim.state().step) +
                                  ", t = " + std::to_string(sim.state().time) +
                                  "; checkpoint written, continue with --resume");
        }
        if (!opt.quiet && (sim.state().step & 255) == 0) {
            const double since = std::chrono::duration<double>(now - last_report).count();
            if (since >= (tty ? 1.0 : 30.0)) {
                last_report = now;
                const double el = std::chrono::duration<double>(now - t0).count();
                const double frac = sim.state().time / duration;
                const double rate = static_cast<double>(sim.state().step - step0) / el;
                const double eta =
                    rate > 0 ? (duration - sim.state().time) / sim.observables().dt / rate : 0.0;
                std::fprintf(
                    stderr,
                    "%st = %.1f / %.1f (%.1f%%)  %.0f steps/s  ETA %.0f s  dt %.3g  mu_f %.4f%s",
                    tty ? "\r" : "", sim.state().time, duration, 100.0 * frac, rate, eta,
                    sim.observables().dt, sim.observables().mu_f, tty ? "" : "\n");
            }
        }
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (tty) std::fprintf(stderr, "\n");
    checkpoint();  // the end state: a finished run can be extended with --resume
    // The outputs end with a sample at the final time; the checkpointed series does not (a run
    // extended from it must see exactly the samples an uninterrupted run takes).
    RunProgress final = prog;
    if (final.series.size() == 0 || final.series.column("t").back() != sim.observables().time)
        final.series.append(sim);

    nlohmann::json summary = make_summary(sc, sim, wall, opt.threads, final);
    if (!final.warnings.empty()) summary["warnings"] = final.warnings;
    if (!opt.sweep_case.is_null()) summary["sweep_case"] = opt.sweep_case;
    write_file_atomic((out / "timeseries.csv").string(), final.series.csv());
    write_series_h5((out / "timeseries.h5").string(), final.series);
    write_file_atomic(summary_path, dump_json(summary));
    return summary;
}

}  // namespace lsm::io
