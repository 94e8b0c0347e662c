// Stick-slip events from the sampled mu_f series (SPEC §4): a slip is a drop of mu_f from a
// running peak by at least `min_drop`; it ends where mu_f stops falling. Computed after the
// run from the samples, which are themselves a deterministic function of the State.
#pragma once

#include <vector>

namespace lsm::io {

struct SlipEvent {
    double t_start = 0.0, t_end = 0.0;  // peak and trough times
    double mu_peak = 0.0, mu_trough = 0.0;
    double heat = 0.0;         // E_h released between t_start and t_end
    double kinetic_max = 0.0;  // largest E_ke sample inside the event
    double radiated = 0.0;     // kinetic_max minus E_ke at the start: the burst of kinetic
                               // (seismic) energy the slip radiated, model energy units
    double slip = 0.0;         // fault slip (Ledger::fault_slip) from start to end, r0
    double vmax = 0.0;
    double drop() const { return mu_peak - mu_trough; }
    double duration() const { return t_end - t_start; }
};

struct SeriesPoint {
    double t, mu_f, E_h, E_th, E_ke, vmax, slip;
    bool loaded;
};

std::vector<SlipEvent> detect_slip_events(const std::vector<SeriesPoint>& s, double min_drop);

// Eq. 97 over whole stick-slip cycles: mu * (E_h(t1) - E_h(t0)) / (E_th(t1) - E_th(t0)) with
// t0, t1 the ends of the first and last detected events; with fewer than two events, over the
// loaded part of the run (biased low when it ends inside a stick phase; `cycles` says which).
struct HeatFriction {
    double mu_h = 0.0;
    double t0 = 0.0, t1 = 0.0;
    int cycles = 0;  // whole cycles in the window (0: not a cycle window)
};
HeatFriction heat_friction(const std::vector<SeriesPoint>& s, const std::vector<SlipEvent>& ev,
                           double mu);

}  // namespace lsm::io
