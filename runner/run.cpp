#include "run.hpp"

#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>
#include <vector>

#include "lsm/digest.hpp"
#include "lsm/stepper.hpp"
#include "events.hpp"
#include "summary.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

struct Sample {
    double t, dt, mu_f, plate_normal, plate_shear, E_ke, E_p, E_f, E_v, E_h, E_h_neg, W_ext, E_th,
        energy_error, vmax, top_z, bottom_z;
    std::int32_t contacts;
    std::int64_t broken;
};

Sample take_sample(const Simulation& sim) {
    const Observables& o = sim.observables();
    const Ledger& L = sim.state().ledger;
    return {o.time,  o.dt,    o.mu_f,   o.plate_normal, o.plate_shear, o.E_ke,
            o.E_p,   L.E_f,   L.E_v,    L.E_h,          L.E_h_neg,     L.W_ext(),
            L.E_th,  o.energy_error,    o.vmax,         o.top_z,       o.bottom_z,
            o.contacts, L.bonds_broken};
}

std::string timeseries_csv(const std::vector<Sample>& samples) {
    std::ostringstream os;
    os.precision(17);
    os << "t,dt,mu_f,plate_normal,plate_shear,E_ke,E_p,E_f,E_v,E_h,E_h_neg,W_ext,E_th,"
          "energy_error,vmax,top_z,bottom_z,contacts,bonds_broken\n";
    for (const Sample& s : samples)
        os << s.t << ',' << s.dt << ',' << s.mu_f << ',' << s.plate_normal << ',' << s.plate_shear
           << ',' << s.E_ke << ',' << s.E_p << ',' << s.E_f << ',' << s.E_v << ',' << s.E_h << ','
           << s.E_h_neg << ',' << s.W_ext << ',' << s.E_th << ',' << s.energy_error << ','
           << s.vmax << ',' << s.top_z << ',' << s.bottom_z << ',' << s.contacts << ','
           << s.broken << '\n';
    return os.str();
}

nlohmann::json null_if_nonfinite(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

nlohmann::json friction_summary(const Model& m, const FrictionCounters& c) {
    const double solves = static_cast<double>(c.solves);
    nlohmann::json j = {
        {"method", to_string(m.params.friction.method)},
        {"solves", c.solves},
        {"pair_solves", c.pair_solves},
        {"largest_system", c.largest_system},
        {"unconverged_solves", c.unconverged},
        {"max_slip_residual", c.max_slip_residual},
        {"pairs_static_or_stopping", c.static_pairs},
        {"pairs_dynamic_or_starting", c.sliding_pairs},
        {"pairs_bouncing", c.bouncing_pairs},
    };
    switch (m.params.friction.method) {
        case FrictionMethod::lsm:
            j["newton_iterations_mean"] = solves > 0 ? static_cast<double>(c.newton_iterations) / solves : 0.0;
            j["newton_iterations_max"] = c.newton_max;
            j["state_iterations"] = c.state_iterations;
            j["max_kkt_residual"] = c.max_kkt_residual;
            j["primal_active_set_rescues"] = c.primal_rescues;
            j["projected_gauss_seidel_rescues"] = c.pgs_rescues;
            j["klu"] = {{"analyses", c.analyses}, {"factorizations", c.factorizations},
                        {"refactorizations", c.refactorizations}};
            break;
        case FrictionMethod::iterative:
            j["iterations_mean"] = solves > 0 ? static_cast<double>(c.iterations) / solves : 0.0;
            j["state_oscillations"] = c.oscillations;
            break;
        case FrictionMethod::cundall:
            j["ks"] = m.params.friction.cundall.ks;
            j["dt_bound_eq38"] = 2.0 * cundall_max_half_step(m.params.friction.cundall.ks, m.params.friction.cundall.c, m.mass);
            j["dt_bound_violations"] = c.cundall_dt_violations;
            break;
        case FrictionMethod::none: break;
    }
    return j;
}

nlohmann::json make_summary(const LoadedScenario& sc, const Simulation& sim, double wall,
                            int threads, double final_error, const std::vector<Sample>& samples) {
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
    };
    j["dt"] = {{"policy", to_string(p.time.policy)}, {"value", p.time.dt}};
    const double steps = static_cast<double>(s.step);
    j["run"] = {
        {"status", "completed"},
        {"steps", s.step},
        {"model_time", s.time},
        {"wall_seconds", wall},
        {"particle_steps_per_second", wall > 0 ? steps * m.n / wall : 0.0},
        {"threads", threads},
        {"code_version", LSM_VERSION},
        {"resumed_from_step", 0},
        {"resumes", 0},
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
    const double eps_h = (L.E_h - L.E_h_neg) != 0.0 ? std::abs(L.E_h_neg / (L.E_h - L.E_h_neg)) : 0.0;
    j["heat"] = {{"E_h", L.E_h}, {"E_h_neg", L.E_h_neg}, {"eps_h", eps_h}, {"E_th", L.E_th}};
    const double mean = L.mu_f_weight > 0 ? L.mu_f_sum / L.mu_f_weight : std::numeric_limits<double>::quiet_NaN();
    const double var = L.mu_f_weight > 0 ? L.mu_f_sq_sum / L.mu_f_weight - mean * mean : std::numeric_limits<double>::quiet_NaN();
    j["mu_f"] = {{"mean", null_if_nonfinite(mean)},
                 {"std", null_if_nonfinite(var >= 0 ? std::sqrt(var) : 0.0)},
                 {"min", null_if_nonfinite(L.mu_f_min)},
                 {"max", null_if_nonfinite(L.mu_f_max)},
                 {"loaded_time", L.mu_f_weight}};
    j["friction"] = friction_summary(m, s.friction);

    std::vector<SeriesPoint> series;
    series.reserve(samples.size());
    for (const Sample& q : samples)
        series.push_back({q.t, q.mu_f, q.E_h, q.E_th, q.E_ke, q.vmax,
                          q.plate_normal > 0.5 * m.normal_force});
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
            ev.push_back({{"t_start", e.t_start}, {"t_end", e.t_end}, {"mu_peak", e.mu_peak},
                          {"mu_trough", e.mu_trough}, {"stress_drop", e.drop()},
                          {"heat", e.heat}, {"kinetic_max", e.kinetic_max}, {"vmax", e.vmax}});
    }
    const double n_ev = static_cast<double>(events.size());
    j["events"] = {
        {"count", events.size()},
        {"min_drop", p.output.event_min_drop},
        {"stress_drop_mean", events.empty() ? 0.0 : drop_sum / n_ev},
        {"stress_drop_max", drop_max},
        {"recurrence_mean", events.size() >= 2 ? (events.back().t_start - events.front().t_start) / (n_ev - 1) : 0.0},
        {"list", ev},
    };
    j["bonds"] = {{"broken", L.bonds_broken}};
    j["contacts"] = {{"final", sim.observables().contacts},
                     {"candidate_list_builds", sim.workspace().candidate_builds}};
    j["state_digest"] = state_digest(s);
    return j;
}

}  // namespace

nlohmann::json run_scenario(const LoadedScenario& sc, const RunOptions& opt) {
    const Params& p = sc.params;
    omp_set_num_threads(opt.threads);

    std::error_code ec;
    fs::create_directories(opt.out_dir, ec);
    if (ec || !fs::is_directory(opt.out_dir))
        throw OutputError("cannot create output directory " + opt.out_dir + ": " +
                          (ec ? ec.message() : "exists and is not a directory"));
    const std::string summary_path = (fs::path(opt.out_dir) / "summary.json").string();
    // A stale summary from an earlier run must not survive a run that fails.
    fs::remove(summary_path, ec);
    if (::access(opt.out_dir.c_str(), W_OK) != 0)
        throw OutputError("output directory " + opt.out_dir + " is not writable");

    Simulation sim(build_two_blocks(p));
    std::vector<std::string> warnings;
    if (p.friction.method == FrictionMethod::cundall) {
        // Eq. 38: the shear spring is stable only for dt/2 < 2 c sqrt(M / (2 K_s)).
        const double bound = 2.0 * cundall_max_half_step(p.friction.cundall.ks, p.friction.cundall.c);
        if (p.time.dt > bound) {
            const std::string msg = "time.dt = " + std::to_string(p.time.dt) +
                                    " violates the Cundall stability bound (Eq. 38) dt < " +
                                    std::to_string(bound) + " for K_s = " +
                                    std::to_string(p.friction.cundall.ks) + ", c = " +
                                    std::to_string(p.friction.cundall.c);
            if (p.friction.cundall.enforce_dt_bound)
                throw scenario_error_at(sc, "time.dt", msg + " (friction.cundall.enforce_dt_bound is set)");
            warnings.push_back(msg);
            if (!opt.quiet) std::fprintf(stderr, "lsm-runner: warning: %s\n", msg.c_str());
        }
    }
    std::vector<Sample> samples;
    const double duration = p.time.duration;
    double next_sample = 0.0;
    const bool tty = !opt.quiet && ::isatty(STDERR_FILENO);
    const auto t0 = std::chrono::steady_clock::now();
    auto last_report = t0;
    // Stop at the step boundary nearest the duration (the time is a sum of steps: round-off).
    while (sim.state().time < duration - 0.5 * p.time.dt) {
        sim.step();
        if (sim.observables().time >= next_sample) {
            samples.push_back(take_sample(sim));
            next_sample += p.output.sample_interval;
        }
        if (!opt.quiet && (sim.state().step & 255) == 0) {
            const auto now = std::chrono::steady_clock::now();
            const double since = std::chrono::duration<double>(now - last_report).count();
            if (since >= (tty ? 1.0 : 30.0)) {
                last_report = now;
                const double el = std::chrono::duration<double>(now - t0).count();
                const double frac = sim.state().time / duration;
                std::fprintf(stderr, "%st = %.1f / %.1f (%.1f%%)  %.0f steps/s  ETA %.0f s  dt %.3g  mu_f %.4f%s",
                             tty ? "\r" : "", sim.state().time, duration, 100.0 * frac,
                             static_cast<double>(sim.state().step) / el, el * (1.0 - frac) / frac,
                             sim.observables().dt, sim.observables().mu_f, tty ? "" : "\n");
            }
        }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (tty) std::fprintf(stderr, "\n");
    samples.push_back(take_sample(sim));

    nlohmann::json summary = make_summary(sc, sim, wall, opt.threads, sim.observables().energy_error, samples);
    if (!warnings.empty()) summary["warnings"] = warnings;
    write_file_atomic((fs::path(opt.out_dir) / "timeseries.csv").string(), timeseries_csv(samples));
    write_file_atomic(summary_path, dump_json(summary));
    return summary;
}

}  // namespace lsm::io
