// Stick-slip events (docs/MODEL.md, "Observables") defined by the fault's motion, seen after every
// step (not from the sampled series, so that the catalogue does not depend on
// output.sample_interval).
//
// The rule (EventRule::of, thresholds from the model's plate speed V and the lattice spacing r0;
// with a loading schedule V is its largest |V|, and slip counts in the sense the plates drive):
//   - onset: the fault's slip rate over a step (Ledger::fault_slip increment / step length)
//     exceeds 2V, the relative speed of the plates that load it: a fault slipping faster than it
//     is loaded unloads, its stress falls;
//   - end: the slip rate is back below V (hysteresis) and no free particle moves faster than 2V
//     (the adaptive step's stick criterion K = 2V, docs/MODEL.md, "Adaptive time step"): the fault
//     has locked and the waves the slip radiated have died down, so that the locking's own
//     back-and-forth (the ringing of mu_f after a slip) belongs to the slip and makes no event of
//     its own;
//   - or end, for a fault that never locks (a sheared gouge sliding on at about the plates' rate,
//     docs/VALIDATION.md, E4): the fault has fallen behind its loading by the loading's
//     displacement over a settling time tau, i.e. the slip excess e = slip - 2V t has dropped by
//     2V tau below its largest value since the onset. A running maximum, so that the jostle of
//     a gouge's slip rate about 2V does not restart the count. tau = 12.8 M/nu (200 time units
//     at the paper's nu = 0.064): by then an arrest's ringing has decayed by e^-6.4 in amplitude
//     (its velocity e-folds every 2M/nu), so on a fault that locks the first rule has ended the
//     event before (none without viscosity: tau infinite);
//   - kept when the slip over the event is at least kMinSlipFraction r0 and, on a fault with
//     friction, the heat E_h released over it is > 0 (a slip slides contacts; a vibration with
//     the contacts stuck makes no heat and no net slip).
// The running state lives in EventDetector, which the checkpoint holds (RunProgress), so that a
// resumed run catalogues exactly what an uninterrupted one does.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "grains.hpp"
#include "lsm/stepper.hpp"

namespace lsm::io {

// Smallest slip of a kept event, in r0. Measured on the flat fault (scenarios/flat_fault.yaml):
// the faces' elastic back-and-forth after a slip moves them ~1e-3 r0 and the locked fault
// creeps ~1e-4 r0 per 100 time units, a slip moves them ~r0 (one lattice spacing per cycle).
// One hundredth of the lattice spacing lies an order of magnitude above the former and two below
// the latter.
inline constexpr double kMinSlipFraction = 0.01;

struct EventRule {
    double onset_rate = 0.0;   // slip rate that starts an event, r0 per time unit (2V)
    double end_rate = 0.0;     // slip rate below which it may end (V)
    double quiet_speed = 0.0;  // |v|max at or below which it may end (2V)
    // fall of the slip excess below its maximum that ends it (2V tau), r0; infinite (the
    // clause off) without viscosity
    double settle_excess = std::numeric_limits<double>::infinity();
    double min_slip = 0.0;      // kept events slip at least this far, r0
    bool heat_required = true;  // kept events release heat (not on a frictionless fault)
    // The loading, for the sense slip is measured in at time t (LoadAt::direction: +1 for a
    // forward drive, -1 under reversed shear; exactly +1 without a schedule).
    LoadingParams loading;
    double sense(double t) const {
        return loading.schedule.empty() ? 1.0 : load_at(loading, t).direction;
    }
    static EventRule of(const Model& m);
};

// What the detector reads after each step.
struct StepRecord {
    double t = 0.0, mu_f = 0.0, E_h = 0.0, E_th = 0.0, E_ke = 0.0, vmax = 0.0, slip = 0.0;
    std::int64_t loaded = 0;  // normal load reached (mu_f meaningful); 8 bytes: no padding
    ContactMotion motion;     // the grains' contact split so far (grains.hpp)
};
static_assert(sizeof(StepRecord) == 8 * 8 + sizeof(ContactMotion), "StepRecord has padding");
// `motion`: the grains' contact split so far (GrainProgress::motion).
StepRecord step_record(const Simulation& sim, const ContactMotion& motion);

struct SlipEvent {
    double t_start = 0.0, t_end = 0.0;  // onset and end (times of the records around the event)
    double mu_peak = 0.0;    // running peak of mu_f from the previous event's end until the slip
    double mu_trough = 0.0;  // lowest mu_f after the peak, before the end
    double t_peak = 0.0, t_trough = 0.0;
    double heat = 0.0;              // E_h released from start to end
    double heat_theoretical = 0.0;  // E_th accrued from start to end (Eq. 96 as stated in
                                    // docs/MODEL.md, "Observables")
    double kinetic_max = 0.0;       // largest E_ke from start to end
    double radiated = 0.0;          // kinetic_max minus E_ke at the start: the burst of kinetic
                                    // (seismic) energy the slip radiated, model energy units
    double slip = 0.0;              // fault slip (Ledger::fault_slip) from start to end, r0
    double vmax = 0.0;              // largest |v|max from start to end
    double E_h_end = 0.0, E_th_end = 0.0;  // the ledger at the end (mu_h over whole cycles)
    ContactMotion motion;  // the grains' contact split from start to end (rolling share)
    double drop() const { return mu_peak - mu_trough; }
    double duration() const { return t_end - t_start; }
};
static_assert(sizeof(SlipEvent) == 14 * sizeof(double) + sizeof(ContactMotion),
              "SlipEvent is checkpointed as bytes");

// The detector's running state: a fixed-layout struct (checkpointed and digested as bytes).
struct EventTracker {
    StepRecord prev;            // the previous record (the slip rate is taken over the step)
    std::int64_t primed = 0;    // prev holds a record
    std::int64_t in_event = 0;  // between an onset and its end
    std::int64_t have_peak = 0;
    StepRecord start;  // the record before the onset's step
    double mu_peak = 0.0, t_peak = 0.0, mu_trough = 0.0, t_trough = 0.0;
    double kinetic_max = 0.0, vmax = 0.0;
    double excess_max = 0.0;  // largest slip excess (slip - 2V t, r0) since the onset
};
static_assert(sizeof(EventTracker) == 2 * sizeof(StepRecord) + 10 * 8, "EventTracker has padding");

class EventDetector {
  public:
    // One step's record; a finished event that passes the rule goes into events().
    void observe(const EventRule& rule, const StepRecord& r);
    const std::vector<SlipEvent>& events() const { return events_; }
    // The checkpoint's view (checkpoint.cpp reads and writes both parts as bytes).
    EventTracker& tracker() { return tracker_; }
    const EventTracker& tracker() const { return tracker_; }
    std::vector<SlipEvent>& mutable_events() { return events_; }

  private:
    void finish(const EventRule& rule, const StepRecord& r);
    EventTracker tracker_;
    std::vector<SlipEvent> events_;
};

// A sample of the series, for the fallback mu_h window (fewer than two events).
struct SeriesPoint {
    double t, E_h, E_th;
    bool loaded;
};

// Eq. 97 over whole stick-slip cycles: mu * (E_h(t1) - E_h(t0)) / (E_th(t1) - E_th(t0)) with
// t0, t1 the ends of the first and last events (the ledger there is in the events, so the window
// does not depend on the sampling); with fewer than two events, over the loaded part of the run
// from the samples (biased low when it ends inside a stick phase; `cycles` says which).
struct HeatFriction {
    double mu_h = 0.0;
    double t0 = 0.0, t1 = 0.0;
    int cycles = 0;  // whole cycles in the window (0: not a cycle window)
};
HeatFriction heat_friction(const std::vector<SeriesPoint>& s, const std::vector<SlipEvent>& ev,
                           double mu);

}  // namespace lsm::io
