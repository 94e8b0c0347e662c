#include "events.hpp"

#include <algorithm>

namespace lsm::io {

std::vector<SlipEvent> detect_slip_events(const std::vector<SeriesPoint>& s, double min_drop) {
    std::vector<SlipEvent> out;
    bool have_peak = false, in_event = false;
    std::size_t peak = 0, trough = 0;
    for (std::size_t k = 0; k < s.size(); ++k) {
        if (!s[k].loaded) continue;
        if (!have_peak) {
            peak = k;
            have_peak = true;
            continue;
        }
        if (!in_event) {
            if (s[k].mu_f >= s[peak].mu_f) {
                peak = k;
            } else if (s[peak].mu_f - s[k].mu_f >= min_drop) {
                in_event = true;
                trough = k;
            }
            continue;
        }
        if (s[k].mu_f <= s[trough].mu_f) {
            trough = k;
            continue;
        }
        // mu_f rose again: the event ended at the trough.
        SlipEvent e;
        e.t_start = s[peak].t;
        e.t_end = s[trough].t;
        e.mu_peak = s[peak].mu_f;
        e.mu_trough = s[trough].mu_f;
        e.heat = s[trough].E_h - s[peak].E_h;
        for (std::size_t q = peak; q <= trough; ++q) {
            e.kinetic_max = std::max(e.kinetic_max, s[q].E_ke);
            e.vmax = std::max(e.vmax, s[q].vmax);
        }
        e.radiated = e.kinetic_max - s[peak].E_ke;
        e.slip = s[trough].slip - s[peak].slip;
        out.push_back(e);
        in_event = false;
        peak = k;
    }
    return out;
}

HeatFriction heat_friction(const std::vector<SeriesPoint>& s, const std::vector<SlipEvent>& ev,
                           double mu) {
    HeatFriction h;
    auto at = [&](double t) {
        const auto it = std::lower_bound(s.begin(), s.end(), t,
                                         [](const SeriesPoint& p, double v) { return p.t < v; });
        return it == s.end() ? s.back() : *it;
    };
    if (s.empty()) return h;
    SeriesPoint a, b;
    if (ev.size() >= 2) {
        a = at(ev.front().t_end);
        b = at(ev.back().t_end);
        h.cycles = static_cast<int>(ev.size()) - 1;
    } else {
        const auto first =
            std::find_if(s.begin(), s.end(), [](const SeriesPoint& p) { return p.loaded; });
        if (first == s.end()) return h;
        a = *first;
        b = s.back();
    }
    h.t0 = a.t;
    h.t1 = b.t;
    const double dth = b.E_th - a.E_th;
    h.mu_h = dth != 0.0 ? mu * (b.E_h - a.E_h) / dth : 0.0;
    return h;
}

}  // namespace lsm::io
