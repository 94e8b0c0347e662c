// Whether a State can be the State of a run of a Model: the invariants the step relies on
// (array sizes, index ranges, sorted friction memory) and those every State a run produces
// keeps (finite numbers, plates moving as rigid rows, speeds under the blow-up limit). A
// checkpoint whose bytes match their checksum can still hold a State written by a program
// defect or by hand; resume asks this first, so that such a State is refused with a reason
// instead of being indexed out of range.
#include <cmath>
#include <string>

#include "lsm/stepper.hpp"

namespace lsm {

namespace {

bool all_finite(const std::vector<double>& v) {
    for (double a : v)
        if (!std::isfinite(a)) return false;
    return true;
}

// Every particle of a plate row has the row's z and velocity (the rows are rigid, Fig. 6).
bool rigid_row(const std::vector<std::int32_t>& row, const State& s) {
    if (row.empty()) return true;
    const auto r = static_cast<std::size_t>(row.front());
    for (std::int32_t p : row) {
        const auto q = static_cast<std::size_t>(p);
        if (s.z[q] != s.z[r] || s.vx[q] != s.vx[r] || s.vz[q] != s.vz[r]) return false;
    }
    return true;
}

}  // namespace

std::string state_mismatch(const Model& m, const State& s) {
    const auto n = static_cast<std::size_t>(m.n);
    if (s.step < 0) return "negative step count";
    // No run takes 2^62 steps (a century of steps at 1 ns each); beyond it the step counter
    // (and the replay's step arithmetic) could overflow.
    if (s.step > (std::int64_t{1} << 62)) return "step count beyond any run (over 2^62)";
    if (!std::isfinite(s.time) || s.time < 0.0) return "time is negative or not finite";
    for (const auto* v : {&s.x, &s.z, &s.vx, &s.vz, &s.heat})
        if (v->size() != n)
            return "per-particle arrays do not have one entry per particle (" + std::to_string(n) +
                   ")";
    if (s.bond_broken.size() != m.bonds.size())
        return "bond_broken does not have one entry per bond (" + std::to_string(m.bonds.size()) +
               ")";
    if (!all_finite(s.x) || !all_finite(s.z) || !all_finite(s.vx) || !all_finite(s.vz) ||
        !all_finite(s.heat))
        return "a position, velocity or heat is not finite";
    if (m.periodic_x)
        for (double x : s.x)
            if (x < 0.0 || x >= m.length_x) return "an x position lies outside [0, length_x)";
    if (!rigid_row(m.top_plate, s) || !rigid_row(m.bottom_plate, s))
        return "a plate row is not rigid (its particles differ in z or velocity)";
    if (!m.top_plate.empty() && !m.bottom_plate.empty()) {
        // Between the plates, or at most one slab height beyond them: a particle further out
        // would have been stopped as a blow-up long before.
        const double top = s.z[static_cast<std::size_t>(m.top_plate.front())];
        const double bottom = s.z[static_cast<std::size_t>(m.bottom_plate.front())];
        const double height = top - bottom;
        if (!(height > 0.0)) return "the top plate is not above the bottom plate";
        for (double z : s.z)
            if (z < bottom - height || z > top + height)
                return "a particle lies further than the slab height beyond the plates";
    }
    for (std::int32_t p : m.free_particles) {
        const auto q = static_cast<std::size_t>(p);
        if (std::hypot(s.vx[q], s.vz[q]) > m.params.limits.max_speed)
            return "a particle is faster than limits.max_speed";
    }

    std::int64_t broken = 0;
    for (std::size_t b = 0; b < s.bond_broken.size(); ++b) {
        if (s.bond_broken[b] > 1) return "bond_broken holds a value other than 0 and 1";
        if (s.bond_broken[b] == 1) {
            if (!std::isfinite(m.r_break_of_class[m.bonds[b].break_class]))
                return "an unbreakable bond is marked broken";
            ++broken;
        }
    }
    if (broken != s.ledger.bonds_broken) return "bonds_broken disagrees with bond_broken";

    const FrictionPairs& f = s.pairs;
    const std::size_t np = f.key.size();
    if (f.state.size() != np || f.accel.size() != np || f.shear.size() != np)
        return "the friction memory arrays differ in length";
    for (std::size_t k = 0; k < np; ++k) {
        const std::uint64_t i = f.key[k] >> 32, j = f.key[k] & 0xffffffffu;
        if (!(i < j && j < n)) return "a friction pair names particles that do not exist";
        if (k > 0 && f.key[k - 1] >= f.key[k]) return "the friction pairs are not sorted";
        if (f.state[k] > static_cast<std::uint8_t>(PairState::bouncing))
            return "a friction pair has an unknown state";
    }
    if (!all_finite(f.accel) || !all_finite(f.shear)) return "friction memory is not finite";

    const DtRecord& d = s.dt;
    const TimeParams& tp = m.params.time;
    if (tp.policy == DtPolicy::fixed) {
        if (d.next != tp.dt) return "the next time step is not the scenario's fixed dt";
    } else if (!(d.next >= std::min(tp.adaptive.dt_min, tp.dt) &&
                 d.next <=
                     std::max({tp.adaptive.dt_max, tp.dt,
                               tp.adaptive.rule == DtRule::predictive ? tp.adaptive.dt_stick
                                                                      : tp.adaptive.dt_max}))) {
        return "the next time step lies outside [dt_min, dt_max] (dt_stick: predictive rule)";
    }
    if (!std::isfinite(d.gamma_memory) || d.gamma_memory < 0.0 || !std::isfinite(d.vmax_prev) ||
        d.vmax_prev < 0.0 || !std::isfinite(d.quiet_time) || d.quiet_time < 0.0)
        return "the adaptive time-step memory is negative or not finite";
    if (!std::isfinite(s.top_plate_shift)) return "the top plate's displacement is not finite";
    const Ledger& L = s.ledger;
    for (double e :
         {L.E0, L.E_f, L.E_v, L.E_h, L.E_h_neg, L.E_th, L.W_H, L.W_top, L.W_bottom, L.max_abs_W,
          L.max_abs_imbalance, L.mu_f_weight, L.mu_f_sum, L.mu_f_sq_sum, L.fault_slip})
        if (!std::isfinite(e)) return "an energy ledger entry is not finite";
    return "";
}

}  // namespace lsm
