#include "summary.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <string>
#include <vector>

#include "events.hpp"
#include "lsm/digest.hpp"

namespace lsm::io {

namespace {

nlohmann::json null_if_nonfinite(double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}

nlohmann::json thread_tuning_section(const ThreadTuningCounters& t) {
    return {{"enabled", t.enabled},
            {"trials", t.trials},
            {"kept_one_thread", t.kept_one_thread},
            {"decided_early", t.decided_early},
            {"steps_on_threads", t.steps_on_threads},
            {"steps_on_one_thread", t.steps_on_one_thread},
            {"trial_seconds_threads", t.trial_seconds_threads},
            {"trial_seconds_one_thread", t.trial_seconds_one_thread}};
}

// FrictionPhaseSeconds (src/lsm/friction.hpp): later_factor is part of later_newton, and
// same_matrix of all the phases together; what the phases leave out of friction_seconds is the
// solve's own bookkeeping and its rescues.
nlohmann::json friction_phases_section(const FrictionSolver& solver) {
    const FrictionPhaseSeconds* p = solver.phase_seconds();
    if (!p) return nullptr;
    return {{"graph", p->graph},
            {"setup", p->setup},
            {"first_newton", p->first_newton},
            {"later_newton", p->later_newton},
            {"later_factor", p->later_factor},
            {"bouncing", p->bouncing},
            {"states", p->states},
            {"same_matrix", p->same_matrix}};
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
            // Cholesky or LDL' for every Newton system; LU with pivoting (KLU) only where D was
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

nlohmann::json model_section(const Model& m) {
    const Params& p = m.params;
    return {
        {"particles", m.n},
        {"nx", m.nx},
        {"rows", m.nrows},
        {"bonds", m.bonds.size()},
        {"breakable_bonds", m.breakable_bonds.size()},
        {"normal_force", m.normal_force},
        {"sigma_n_mpa", p.loading.sigma_n_mpa},
        {"plate_speed", m.plate_speed},
        {"normal_load_mode", to_string(p.loading.mode)},
        {"mu", m.mu()},
        {"viscosity", m.viscosity()},
        {"friction_method", to_string(p.friction.method)},
        {"gouge", gouge_summary(m)},
        {"fault_amplitude", p.geometry.fault.amplitude},
        {"geometry_seed", p.geometry.seed},
    };
}

// The machine spring at the end of the run (loading.machine_stiffness_mpa_per_r0; docs/MODEL.md,
// "Machine stiffness"): its stiffness, the load point's and the top plate's displacements, the
// extension between them, and what the spring pulls with, per plate particle and over F_n.
nlohmann::json machine_section(const Model& m, const State& s) {
    const double u = load_point_displacement(m.params.loading, s.time) * model_vp();
    const double e = u - s.top_plate_shift;
    const double force = m.machine_stiffness * e;
    return {{"stiffness_mpa_per_r0", m.params.loading.machine_stiffness_mpa_per_r0},
            {"stiffness", m.machine_stiffness},
            {"load_point_displacement", u},
            {"top_plate_displacement", s.top_plate_shift},
            {"extension", e},
            {"force_per_plate_particle", force},
            {"force_over_normal_force", force / m.normal_force},
            {"energy", 0.5 * static_cast<double>(m.top_plate.size()) * force * e}};
}

nlohmann::json dt_section(const Params& p, const State& s) {
    const DtRecord& dr = s.dt;
    nlohmann::json hist = nlohmann::json::array();
    for (int b = 0; b < DtRecord::kBins; ++b)
        hist.push_back({{"dt_from", std::pow(10.0, -2.0 + 2.0 * b / DtRecord::kBins)},
                        {"dt_to", std::pow(10.0, -2.0 + 2.0 * (b + 1) / DtRecord::kBins)},
                        {"model_time", dr.histogram[b]}});
    nlohmann::json j = {{"policy", to_string(p.time.policy)},
                        {"initial", p.time.dt},
                        {"min", dr.min},
                        {"mean", s.step > 0 ? s.time / static_cast<double>(s.step) : 0.0},
                        {"max", dr.max},
                        {"redone_steps", dr.redone},
                        {"max_precision_factor", dr.max_precision_factor},
                        {"time_histogram", hist}};
    if (p.time.policy == DtPolicy::adaptive) {
        const AdaptiveParams& a = p.time.adaptive;
        j["adaptive"] = {{"dt0", a.dt0},      {"dt_min", a.dt_min},   {"dt_max", a.dt_max},
                         {"K", a.K},          {"K_prime", a.K_prime}, {"gamma1", a.gamma1},
                         {"gamma2", a.gamma2}};
        if (a.rule != DtRule::paper) {  // (the paper's rule: the summary as before)
            j["adaptive"]["rule"] = to_string(a.rule);
            j["adaptive"]["dt_stick"] = a.dt_stick;
            j["adaptive"]["redo_fraction"] = a.redo_fraction;
            j["adaptive"]["stick_after"] = a.stick_after;
            j["adaptive"]["rise_factor"] = a.rise_factor;
        }
    }
    return j;
}

nlohmann::json energy_section(const Ledger& L, const Observables& o) {
    return {
        {"max_error", L.max_energy_error()},
        {"final_error", o.energy_error},
        {"E0", L.E0},
        {"E_ke", o.E_ke},
        {"E_p", o.E_p},
        {"E_f", L.E_f},
        {"E_v", L.E_v},
        {"E_h", L.E_h},
        {"W_H", L.W_H},
        {"W_top", L.W_top},
        {"W_bottom", L.W_bottom},
        {"W_ext", L.W_ext()},
        // Share of the horizontal plate work dissipated by the artificial viscosity (docs/MODEL.md,
        // "Units and interactions": a block dragged at V feels nu V per particle; reported, not
        // hidden).
        {"viscous_share_of_W_H", L.W_H != 0.0 ? L.E_v / L.W_H : 0.0},
    };
}

nlohmann::json mu_f_section(const Ledger& L) {
    const double mean =
        L.mu_f_weight > 0 ? L.mu_f_sum / L.mu_f_weight : std::numeric_limits<double>::quiet_NaN();
    const double var = L.mu_f_weight > 0 ? L.mu_f_sq_sum / L.mu_f_weight - mean * mean
                                         : std::numeric_limits<double>::quiet_NaN();
    return {{"mean", null_if_nonfinite(mean)},
            {"std", null_if_nonfinite(var >= 0 ? std::sqrt(var) : 0.0)},
            {"min", null_if_nonfinite(L.mu_f_min)},
            {"max", null_if_nonfinite(L.mu_f_max)},
            {"loaded_time", L.mu_f_weight}};
}

// The samples the mu_h fallback window reads (fewer than two events), from the series' columns.
std::vector<SeriesPoint> heat_samples(const Model& m, const Series& S) {
    std::vector<SeriesPoint> series;
    series.reserve(S.size());
    const auto &t = S.column("t"), &eh = S.column("E_h"), &eth = S.column("E_th"),
               &pn = S.column("plate_normal");
    for (std::size_t q = 0; q < S.size(); ++q)
        series.push_back({t[q], eh[q], eth[q], normal_load_reached(m, pn[q])});
    return series;
}

// The loading schedule segment by segment (loading.schedule), from the sampled series: the
// segment's own values; its steady mu_f (Eq. 95; mean of the loaded samples over the segment's
// last half, the samples being evenly spaced in time); its peak mu_f and when (after a hold: the
// healed strength on reloading), and the peak over its last half (its steady cycles'); the fault
// slip (Ledger::fault_slip, in the sense of the drive) and the heat E_h (Eqs. 75-77) from the last
// sample at or before its start to the last sample before its end. Segments the run did not reach
// are left out. Figures depend on output.sample_interval (one sample interval at each end).
nlohmann::json schedule_section(const Model& m, const Series& S, double t_run) {
    const LoadingParams& l = m.params.loading;
    const auto &t = S.column("t"), &mu = S.column("mu_f"), &slip = S.column("fault_slip"),
               &eh = S.column("E_h"), &pn = S.column("plate_normal");
    nlohmann::json segs = nlohmann::json::array();
    const std::size_t n = S.size();
    for (std::size_t k = 0; k < l.schedule.size(); ++k) {
        const double t0 = segment_start(l, k);
        if (t0 >= t_run) break;
        // The last segment's values hold after its end: it lasts to the run's end.
        const double t1 = k + 1 == l.schedule.size() ? std::max(t_run, segment_start(l, k + 1))
                                                     : std::min(segment_start(l, k + 1), t_run);
        const double half = t0 + 0.5 * (t1 - t0);
        std::size_t first = 0, last = 0, samples = 0, steady_n = 0;
        bool have_last = false;
        double steady = 0.0, peak = -std::numeric_limits<double>::infinity(), t_peak = 0.0;
        double peak_late = -std::numeric_limits<double>::infinity();
        for (std::size_t q = 0; q < n; ++q) {
            if (t[q] <= t0) first = q;
            if (t[q] < t0 || t[q] >= t1) continue;
            last = q;
            have_last = true;
            ++samples;
            if (!normal_load_reached(m, pn[q])) continue;
            if (mu[q] > peak) {
                peak = mu[q];
                t_peak = t[q];
            }
            if (t[q] >= half) {
                peak_late = std::max(peak_late, mu[q]);
                steady += mu[q];
                ++steady_n;
            }
        }
        const LoadAt v = segment_load(l, k);
        nlohmann::json g = {{"index", k},
                            {"t_start", t0},
                            {"t_end", t1},
                            {"plate_speed_vp", v.plate_speed_vp},
                            {"sigma_n_mpa", v.sigma_n_mpa},
                            {"samples", samples}};
        g["mu_f_steady"] = steady_n > 0 ? nlohmann::json(steady / static_cast<double>(steady_n))
                                        : nlohmann::json();
        g["mu_f_peak"] = std::isfinite(peak) ? nlohmann::json(peak) : nlohmann::json();
        g["t_peak"] = std::isfinite(peak) ? nlohmann::json(t_peak) : nlohmann::json();
        g["mu_f_peak_late"] =
            std::isfinite(peak_late) ? nlohmann::json(peak_late) : nlohmann::json();
        g["slip"] = have_last ? v.direction * (slip[last] - slip[first]) : 0.0;
        g["heat"] = have_last ? eh[last] - eh[first] : 0.0;
        segs.push_back(g);
    }
    return {{"ramp", l.schedule_ramp}, {"segments", segs}};
}

// Size distribution of the events: counts of stress drops in bins of a quarter decade from
// min_drop up (the paper's "broad distribution of event sizes", Fig. 14); events with smaller
// drops are counted apart (below_min_drop).
nlohmann::json size_distribution(const std::vector<SlipEvent>& events, double min_drop,
                                 double drop_max) {
    nlohmann::json size_bins = nlohmann::json::array();
    if (events.empty() || !(min_drop > 0.0) || drop_max < min_drop) return size_bins;
    auto bin_of = [&](double drop) {  // drops >= min_drop: bins 0, 1, ...
        return std::max(0, static_cast<int>(std::floor(4.0 * std::log10(drop / min_drop))));
    };
    std::vector<std::int64_t> counts(static_cast<std::size_t>(bin_of(drop_max)) + 1, 0);
    for (const SlipEvent& e : events)
        if (e.drop() >= min_drop) ++counts[static_cast<std::size_t>(bin_of(e.drop()))];
    for (std::size_t b = 0; b < counts.size(); ++b) {
        const double from = min_drop * std::pow(10.0, 0.25 * static_cast<double>(b));
        size_bins.push_back(
            {{"drop_from", from}, {"drop_to", from * std::pow(10.0, 0.25)}, {"count", counts[b]}});
    }
    return size_bins;
}

// A contact split's figures (grains.hpp): the two rolling shares and the heat rolling kept
// from being made.
nlohmann::json motion_json(const ContactMotion& c) {
    return {{"rolling_share", null_if_nonfinite(rolling_share(c))},
            {"rolling_share_unweighted", null_if_nonfinite(rolling_share_unweighted(c))},
            {"slip", c.slip},
            {"centre_motion", c.centre},
            {"slip_heat", c.slip_heat},
            {"centre_heat", c.centre_heat},
            {"rolling_heat", rolling_heat(c)},
            {"rotation_heat", c.rotation_heat},
            {"deformation_heat", c.deformation_heat}};
}

// The grains as bodies at the end of the run (rotation from the start), and the contact split
// over the run, inside the events and between them, beside the heat deficit E_th - E_h of each.
nlohmann::json grains_section(const Simulation& sim, const RunProgress& prog,
                              const GrainBodies& bodies) {
    std::vector<GrainKinematics> k;
    bodies.kinematics(sim.state(), k);
    double sum_abs = 0.0, max_abs = 0.0, omega_sq = 0.0;
    std::int64_t inverted = 0;
    for (std::size_t g = 0; g < k.size(); ++g) {
        if (!bodies.rigid(g)) continue;
        omega_sq += k[g].omega * k[g].omega;
        if (k[g].inverted) {  // no rotation to report (GrainKinematics::inverted)
            ++inverted;
            continue;
        }
        const double rot = std::abs(GrainBodies::rotation(k[g], prog.grains.turns[g]));
        sum_abs += rot;
        max_abs = std::max(max_abs, rot);
    }
    const auto n_rigid = static_cast<double>(bodies.rigid_count());
    const auto n_rotating = static_cast<double>(bodies.rigid_count() - inverted);
    const Ledger& L = sim.state().ledger;
    const ContactMotion& run = prog.grains.motion;
    ContactMotion in_events;
    double deficit_events = 0.0;
    for (const SlipEvent& e : prog.events.events()) {
        in_events = in_events + e.motion;
        deficit_events += e.heat_theoretical - e.heat;
    }
    const double deficit = L.E_th - L.E_h;
    auto with_deficit = [](nlohmann::json j, const ContactMotion& c, double d) {
        j["heat_deficit"] = d;
        j["rolling_heat_over_deficit"] =
            d != 0.0 ? nlohmann::json(rolling_heat(c) / d) : nlohmann::json();
        return j;
    };
    return {{"count", bodies.rigid_count()},
            {"singles", static_cast<std::int64_t>(bodies.size()) - bodies.rigid_count()},
            {"inverted", inverted},
            {"mean_abs_rotation", n_rotating > 0 ? sum_abs / n_rotating : 0.0},
            {"max_abs_rotation", max_abs},
            {"angular_velocity_rms", n_rigid > 0 ? std::sqrt(omega_sq / n_rigid) : 0.0},
            {"rolling_share", null_if_nonfinite(rolling_share(run))},  // = contacts.rolling_share
            {"contacts", with_deficit(motion_json(run), run, deficit)},
            {"in_events", with_deficit(motion_json(in_events), in_events, deficit_events)},
            {"between_events", with_deficit(motion_json(run - in_events), run - in_events,
                                            deficit - deficit_events)}};
}

// min_drop: output.event_min_drop, the size histogram's lowest edge.
nlohmann::json events_section(const Model& m, const EventDetector& detector, double min_drop) {
    const std::vector<SlipEvent>& events = detector.events();
    const Params& p = m.params;
    const EventRule rule = EventRule::of(m);
    nlohmann::json ev = nlohmann::json::array();
    double drop_sum = 0.0, drop_max = 0.0;
    std::int64_t below = 0;
    for (const SlipEvent& e : events) {
        drop_sum += e.drop();
        drop_max = std::max(drop_max, e.drop());
        if (e.drop() < min_drop) ++below;
        if (ev.size() >= 1000) continue;
        ev.push_back({{"t_start", e.t_start},
                      {"t_end", e.t_end},
                      {"t_peak", e.t_peak},
                      {"t_trough", e.t_trough},
                      {"mu_peak", e.mu_peak},
                      {"mu_trough", e.mu_trough},
                      {"stress_drop", e.drop()},
                      {"stress_drop_mpa", e.drop() * p.loading.sigma_n_mpa},
                      {"duration", e.duration()},
                      {"slip", e.slip},
                      {"heat", e.heat},
                      {"heat_theoretical", e.heat_theoretical},
                      {"radiated", e.radiated},
                      {"kinetic_max", e.kinetic_max},
                      {"vmax", e.vmax}});
        if (!m.grains.empty()) {  // the grains' contact split in the event
            ev.back()["rolling_share"] = null_if_nonfinite(rolling_share(e.motion));
            ev.back()["rolling_heat"] = rolling_heat(e.motion);
        }
    }
    // Recurrence: the intervals between successive onsets, their mean and spread.
    double rec_mean = 0.0, rec_std = 0.0;
    if (events.size() >= 2) {
        const double n_int = static_cast<double>(events.size() - 1);
        rec_mean = (events.back().t_start - events.front().t_start) / n_int;
        double sq = 0.0;
        for (std::size_t k = 1; k < events.size(); ++k) {
            const double d = events[k].t_start - events[k - 1].t_start - rec_mean;
            sq += d * d;
        }
        rec_std = std::sqrt(sq / n_int);
    }
    const double n_ev = static_cast<double>(events.size());
    return {
        {"count", events.size()},
        // A slip that began and had not ended when the run did (not in the catalogue).
        {"open_at_end", detector.tracker().in_event != 0},
        {"rule",
         {{"onset_slip_rate", rule.onset_rate},
          {"end_slip_rate", rule.end_rate},
          {"quiet_speed", rule.quiet_speed},
          {"min_slip", rule.min_slip},
          {"heat_required", rule.heat_required}}},
        {"min_drop", min_drop},
        {"below_min_drop", below},
        {"stress_drop_mean", events.empty() ? 0.0 : drop_sum / n_ev},
        {"stress_drop_max", drop_max},
        {"size_distribution", size_distribution(events, min_drop, drop_max)},
        {"recurrence_mean", rec_mean},
        {"recurrence_std", rec_std},
        {"list", ev},
    };
}

// Bonds by class (inside blocks, inside grains, between grains, gouge-block): how many the
// lattice has, how many may break, how many did.
nlohmann::json bonds_section(const Model& m, const State& s) {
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
    return {{"broken", s.ledger.bonds_broken}, {"by_class", by_class}};
}

}  // namespace

// What the finished run's figures cannot mean (issue 17): a fault never loaded, mu_h without a
// whole slip cycle, a time series too coarse for the events. Recomputed from the run's record
// each time a summary is written, so they are never carried into a checkpoint.
namespace {
std::vector<std::string> end_of_run_warnings(const LoadedScenario& sc,
                                             const std::vector<SeriesPoint>& samples,
                                             const std::vector<SlipEvent>& events,
                                             const HeatFriction& hf) {
    std::vector<std::string> w;
    if (sc.params.friction.method == FrictionMethod::none || samples.empty()) return w;
    const auto short_number = [](double v) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%.4g", v);
        return std::string(buf);
    };
    const bool loaded =
        std::any_of(samples.begin(), samples.end(), [](const SeriesPoint& q) { return q.loaded; });
    if (!loaded) {
        w.push_back("the fault never reached its normal load in this run (t = " +
                    short_number(samples.back().t) +
                    "): mu_f, mu_h and the events mean nothing yet; run longer (time.duration)");
        return w;
    }
    if (hf.cycles == 0)
        w.push_back("heat.mu_h is not over whole slip cycles (" + std::to_string(events.size()) +
                    " slip events; Eq. 97 needs two or more): it is not the paper's mu_h");
    double shortest = std::numeric_limits<double>::infinity();
    for (const SlipEvent& e : events) shortest = std::min(shortest, e.duration());
    if (std::isfinite(shortest) && sc.run.output.sample_interval > shortest)
        w.push_back("output.sample_interval = " + short_number(sc.run.output.sample_interval) +
                    " is longer than the shortest slip event (" + short_number(shortest) +
                    " time units): the time series does not resolve the events (the event "
                    "catalogue is taken every step)");
    return w;
}
}  // namespace

nlohmann::json make_summary(const LoadedScenario& sc, const Simulation& sim,
                            const RunProgress& prog, const Invocation& inv,
                            const GrainBodies& grains) {
    const Model& m = sim.model();
    const State& s = sim.state();
    const Ledger& L = s.ledger;
    const Params& p = m.params;
    const double wall = inv.wall_seconds;
    nlohmann::json j;
    j["format"] = "lsm-summary/1";
    j["scenario"] = {{"name", sc.run.name}, {"sha256", sc.sha256}, {"source", sc.source}};
    j["model"] = model_section(m);
    j["dt"] = dt_section(p, s);
    j["run"] = {
        {"status", "completed"},
        {"steps", s.step},
        {"model_time", s.time},
        {"wall_seconds", wall},
        // The rate of this invocation: its steps over its wall time (a resumed run's earlier
        // pieces took wall time this process did not measure).
        {"particle_steps_per_second", wall > 0 ? static_cast<double>(inv.steps) * m.n / wall : 0.0},
        {"threads", inv.threads},
        {"code_version", LSM_VERSION},
        {"resumed_from_step", prog.resumed_from_step},
        {"resumes", prog.resumes},
    };
    j["energy"] = energy_section(L, sim.observables());
    const double eps_h =
        (L.E_h - L.E_h_neg) != 0.0 ? std::abs(L.E_h_neg / (L.E_h - L.E_h_neg)) : 0.0;
    j["heat"] = {{"E_h", L.E_h}, {"E_h_neg", L.E_h_neg}, {"eps_h", eps_h}, {"E_th", L.E_th}};
    j["mu_f"] = mu_f_section(L);
    j["friction"] = friction_summary(m, s.friction);
    // What this invocation did (differs between an interrupted-and-resumed run and one that
    // never stopped, like the wall time).
    j["process"] = {{"wall_seconds", wall},
                    {"symbolic_analyses", sim.friction_solver().pattern_analyses()},
                    {"components_kept", sim.friction_solver().factors_kept()},
                    {"candidate_list_builds", sim.workspace().candidate_builds},
                    // Share of this invocation's wall time spent solving friction (the paper:
                    // up to 40 % in gouge runs).
                    {"friction_seconds", sim.workspace().friction_seconds},
                    {"friction_share", wall > 0 ? sim.workspace().friction_seconds / wall : 0.0},
                    // The same seconds by phase of the solve (lsm; null for the other methods).
                    {"friction_phase_seconds", friction_phases_section(sim.friction_solver())},
                    // Share spent following the grains (runner/grains.hpp), outside the step.
                    {"grain_seconds", inv.grain_seconds},
                    {"grain_share", wall > 0 ? inv.grain_seconds / wall : 0.0},
                    // Steps with the loops on the threads and on one (thread_tuner.hpp).
                    {"thread_tuning", thread_tuning_section(inv.thread_tuning)}};
    const std::vector<SlipEvent>& events = prog.events.events();
    const std::vector<SeriesPoint> samples = heat_samples(m, prog.series);
    const HeatFriction hf = heat_friction(samples, events, m.mu());
    j["heat"]["mu_h"] = hf.mu_h;
    j["heat"]["mu_h_window"] = {hf.t0, hf.t1};
    j["heat"]["mu_h_cycles"] = hf.cycles;
    j["events"] = events_section(m, prog.events, sc.run.output.event_min_drop);
    j["bonds"] = bonds_section(m, s);
    if (!p.loading.schedule.empty()) j["schedule"] = schedule_section(m, prog.series, s.time);
    if (m.compliant_machine()) j["machine"] = machine_section(m, s);
    if (grains.size() > 0) j["grains"] = grains_section(sim, prog, grains);
    j["contacts"] = {{"final", sim.observables().contacts}};
    j["state_digest"] = state_digest(s);
    std::vector<std::string> warnings = prog.warnings;
    for (std::string& w : end_of_run_warnings(sc, samples, events, hf))
        warnings.push_back(std::move(w));
    if (!warnings.empty()) j["warnings"] = warnings;
    return j;
}

}  // namespace lsm::io
