#include "events.hpp"

#include <algorithm>
#include <limits>

namespace lsm::io {

EventRule EventRule::of(const Model& m) {
    // The plates' relative speed (top +V, bottom -V); a schedule's largest (holds included, the
    // thresholds stay those of the loading that drives the fault fastest).
    const LoadingParams& l = m.params.loading;
    const double v_load =
        2.0 * (l.schedule.empty() ? m.plate_speed : largest_speed_vp(l) * model_vp());
    EventRule r;
    r.loading = l;
    r.onset_rate = v_load;
    r.end_rate = 0.5 * v_load;
    r.quiet_speed = v_load;
    // 2V tau, tau = 12.8 M/nu (events.hpp).
    const double nu = m.viscosity();
    r.settle_excess =
        nu > 0.0 ? v_load * 12.8 * m.mass / nu : std::numeric_limits<double>::infinity();
    r.min_slip = kMinSlipFraction;  // r0 = 1 in model units
    r.heat_required = m.params.friction.method != FrictionMethod::none && m.mu() > 0.0;
    return r;
}

StepRecord step_record(const Simulation& sim, const ContactMotion& motion) {
    const Observables& o = sim.observables();
    const Ledger& L = sim.state().ledger;
    return {o.time, o.mu_f, L.E_h, L.E_th, o.E_ke, o.vmax, L.fault_slip, o.loaded ? 1 : 0, motion};
}

void EventDetector::observe(const EventRule& rule, const StepRecord& r) {
    EventTracker& k = tracker_;
    if (!r.loaded) {  // mu_f means nothing yet (or any more): no event, no peak
        k.in_event = 0;
        k.have_peak = 0;
        k.prev = r;
        k.primed = 1;
        return;
    }
    const double h = r.t - k.prev.t;
    const double rate =
        k.primed && k.prev.loaded && h > 0.0 ? rule.sense(r.t) * ((r.slip - k.prev.slip) / h) : 0.0;
    // The slip excess over the loading (events.hpp), in the sense of the drive.
    const double excess = rule.sense(r.t) * r.slip - rule.onset_rate * r.t;
    if (!k.have_peak || r.mu_f > k.mu_peak) {  // the peak before the slip (and its rise in it)
        k.mu_peak = r.mu_f;
        k.t_peak = r.t;
        k.mu_trough = r.mu_f;
        k.t_trough = r.t;
        k.have_peak = 1;
    }
    if (!k.in_event) {
        if (rate > rule.onset_rate) {
            k.in_event = 1;
            k.start = k.prev;  // the step in which the fault outran the plates is the event's
            k.mu_trough = r.mu_f;
            k.t_trough = r.t;
            k.kinetic_max = std::max(k.prev.E_ke, r.E_ke);
            k.vmax = std::max(k.prev.vmax, r.vmax);
            k.excess_max = excess;
        }
    } else {
        if (r.mu_f < k.mu_trough) {
            k.mu_trough = r.mu_f;
            k.t_trough = r.t;
        }
        k.kinetic_max = std::max(k.kinetic_max, r.E_ke);
        k.vmax = std::max(k.vmax, r.vmax);
        k.excess_max = std::max(k.excess_max, excess);
        const bool locked = rate < rule.end_rate && r.vmax <= rule.quiet_speed;
        const bool fell_behind = k.excess_max - excess >= rule.settle_excess;
        if (locked || fell_behind) finish(rule, r);
    }
    k.prev = r;
    k.primed = 1;
}

void EventDetector::finish(const EventRule& rule, const StepRecord& r) {
    EventTracker& k = tracker_;
    SlipEvent e;
    e.t_start = k.start.t;
    e.t_end = r.t;
    e.mu_peak = k.mu_peak;
    e.t_peak = k.t_peak;
    // The peak may be set in the event's own rise; the trough is the lowest mu_f after it.
    e.mu_trough = k.mu_trough;
    e.t_trough = k.t_trough;
    e.heat = r.E_h - k.start.E_h;
    e.heat_theoretical = r.E_th - k.start.E_th;
    e.kinetic_max = k.kinetic_max;
    e.radiated = k.kinetic_max - k.start.E_ke;
    e.slip = r.slip - k.start.slip;
    e.vmax = k.vmax;
    e.E_h_end = r.E_h;
    e.E_th_end = r.E_th;
    e.motion = r.motion - k.start.motion;
    if (rule.sense(r.t) * e.slip >= rule.min_slip && (!rule.heat_required || e.heat > 0.0))
        events_.push_back(e);
    k.in_event = 0;
    // The next peak is looked for from here on.
    k.mu_peak = r.mu_f;
    k.t_peak = r.t;
    k.mu_trough = r.mu_f;
    k.t_trough = r.t;
    k.have_peak = 1;
}

HeatFriction heat_friction(const std::vector<SeriesPoint>& s, const std::vector<SlipEvent>& ev,
                           double mu) {
    HeatFriction h;
    double dh = 0.0, dth = 0.0;
    if (ev.size() >= 2) {
        h.t0 = ev.front().t_end;
        h.t1 = ev.back().t_end;
        h.cycles = static_cast<int>(ev.size()) - 1;
        dh = ev.back().E_h_end - ev.front().E_h_end;
        dth = ev.back().E_th_end - ev.front().E_th_end;
    } else {
        const auto first =
            std::find_if(s.begin(), s.end(), [](const SeriesPoint& p) { return p.loaded; });
        if (first == s.end()) return h;
        h.t0 = first->t;
        h.t1 = s.back().t;
        dh = s.back().E_h - first->E_h;
        dth = s.back().E_th - first->E_th;
    }
    h.mu_h = dth != 0.0 ? mu * dh / dth : 0.0;
    return h;
}

}  // namespace lsm::io
