#include "step_limit.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "lsm/stability.hpp"

namespace lsm::io {

namespace {
std::string number(double v, int digits = 6) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    return buf;
}
}  // namespace

StepLimitCheck check_step_limit(const LoadedScenario& sc, const Model& m, const State& s) {
    const Params& p = sc.params;
    StepLimitCheck c;
    // The lattice without cundall's shear springs: those are capped at the dynamic friction
    // and have their own bound (Eq. 38), warned about or refused in run.cpp.
    StabilityOptions opt;
    opt.cundall_springs = false;
    // The normal load F_n per plate particle compresses the lattice uniaxially (x is periodic):
    // strain F_n / (C11 r0), C11 = 3 sqrt(3) k / 4 the lattice's P-wave modulus, the inverse of
    // Eq. 92 (sigma_n / (rho Vp^2)). Compression along z stiffens the lattice (the inclined
    // bonds turn towards x; docs/VALIDATION.md).
    // With a loading schedule, the largest load it applies (the stiffest lattice). Eq. 92
    // divides by rho Vp^2: each key in range can still give a modulus or a force that is not a
    // finite positive number (e.g. Vp 1e300 km/s: F_n underflows to 0).
    const double modulus =
        p.loading.rho_kg_m3 * (p.loading.vp_km_s * 1.0e3) * (p.loading.vp_km_s * 1.0e3);
    if (!(std::isfinite(modulus) && modulus > 0.0))
        throw scenario_error_at(sc, "loading.vp_km_s",
                                "rho Vp^2 = " + number(modulus) +
                                    " Pa (loading.rho_kg_m3 times loading.vp_km_s squared) is not "
                                    "a finite positive modulus: Eq. 92 cannot convert the normal "
                                    "stress into a force");
    double fn = m.normal_force;
    std::string fn_key = "loading.sigma_n_mpa";
    for (std::size_t k = 0; k <= p.loading.schedule.size(); ++k) {
        const bool segment = k < p.loading.schedule.size();
        const double sigma =
            segment ? segment_load(p.loading, k).sigma_n_mpa : p.loading.sigma_n_mpa;
        const double f = normal_force_from_mpa(sigma, p.loading.rho_kg_m3, p.loading.vp_km_s);
        const std::string key = segment ? "loading.schedule[" + std::to_string(k) + "].sigma_n_mpa"
                                        : "loading.sigma_n_mpa";
        if (!(std::isfinite(f) && f > 0.0))
            throw scenario_error_at(sc, key,
                                    number(sigma) + " MPa gives F_n = " + number(f) +
                                        " per plate particle (Eq. 92, rho Vp^2 = " +
                                        number(modulus) + " Pa): not a finite positive force");
        if (f > fn) {
            fn = f;
            fn_key = key;
        }
    }
    const double strain = 4.0 * fn / (3.0 * std::sqrt(3.0) * m.k);
    const bool loaded = !m.top_plate.empty() && !m.bottom_plate.empty() && strain > 0.0;
    // The lattice is a linear-elastic model of small strains. Under a uniaxial strain of 1 its
    // bonds along z would have no length left; well before that (~0.3 on the flat fault) a plate
    // row is pushed through its block, which the step then stops (Simulation::plates_failure).
    constexpr double kLargeStrain = 0.1, kImpossibleStrain = 1.0;
    if (loaded && strain >= kImpossibleStrain)
        throw scenario_error_at(sc, fn_key,
                                "the normal load F_n = " + number(fn) +
                                    " per plate particle (Eq. 92) would compress the lattice by " +
                                    number(100.0 * strain, 3) +
                                    " % along z (F_n / (C11 r0), C11 = 3 sqrt(3) k / 4): more than "
                                    "its whole height");
    if (loaded && strain > kLargeStrain) {
        c.warnings.push_back(fn_key + ": the normal load F_n = " + number(fn) +
                             " per plate particle (Eq. 92) compresses the lattice by " +
                             number(100.0 * strain, 3) +
                             " % along z, far beyond the small strains of the linear lattice "
                             "model; above ~30 % a plate can be pushed through its block");
    }

    // The two estimates are independent (each its own fixed-seed Lanczos run): on two threads
    // at once when there are (the same values either way).
#pragma omp parallel sections if (loaded)
    {
#pragma omp section
        c.limit_initial = estimate_stability(m, s, opt).dt_limit;
#pragma omp section
        if (loaded)
            c.limit_loaded =
                estimate_stability(m, strained_state(m, s, 0.0, -strain, 0.0), opt).dt_limit;
    }
    if (!loaded) c.limit_loaded = c.limit_initial;
    c.limit = std::min(c.limit_initial, c.limit_loaded);
    if (!(c.limit > 0.0)) return c;  // nothing can vibrate

    const double margin = sc.run.checks.step_limit_margin;
    auto check = [&](const std::string& key, double dt) {
        const std::string what = key + " = " + number(dt) + " ";
        const std::string limit = "the step limit 2/omega_max = " + number(c.limit) +
                                  " measured on this lattice under its normal load (unloaded " +
                                  number(c.limit_initial) +
                                  "; velocity Verlet is unstable above it)";
        if (dt >= c.limit) {
            const std::string msg = what + "is above " + limit;
            if (!sc.run.checks.allow_unstable_dt)
                throw scenario_error_at(sc, key,
                                        msg + "; set time.allow_unstable_dt to run it anyway");
            c.warnings.push_back(msg + " (time.allow_unstable_dt is set: expect a blow-up)");
        } else if (dt >= (1.0 - margin) * c.limit) {
            c.warnings.push_back(
                what + "is within time.step_limit_margin = " + number(margin) + " of " + limit +
                ": shear lowers the limit as the blocks load, and the run may blow up or lose "
                "accuracy; a step below " +
                number((1.0 - margin) * c.limit) + " keeps the margin");
        }
    };
    if (p.time.policy == DtPolicy::fixed) {
        check("time.dt", p.time.dt);
    } else {
        const bool stick = p.time.adaptive.rule == DtRule::predictive;
        if (stick)
            check("time.adaptive.dt_stick", p.time.adaptive.dt_stick);
        else
            check("time.adaptive.dt_max", p.time.adaptive.dt_max);
        const double largest = stick ? p.time.adaptive.dt_stick : p.time.adaptive.dt_max;
        if (p.time.dt > largest) check("time.dt", p.time.dt);
    }
    return c;
}

std::string check_step_limit_now(const ScenarioValues& v, const Model& m, const State& s,
                                 const std::vector<std::string>& warnings) {
    const Params& p = v.params;
    StabilityOptions opt;
    opt.cundall_springs = false;  // as at the start (check_step_limit)
    const double limit = estimate_stability(m, s, opt).dt_limit;
    if (!(limit > 0.0)) return "";
    const bool fixed = p.time.policy == DtPolicy::fixed;
    const bool stick = !fixed && p.time.adaptive.rule == DtRule::predictive;
    const double dt = fixed ? p.time.dt : stick ? p.time.adaptive.dt_stick : p.time.adaptive.dt_max;
    const double margin = v.run.checks.step_limit_margin;
    const bool above = dt >= limit;
    if (!above && dt < (1.0 - margin) * limit) return "";
    const std::string kind = above ? "is above the step limit measured at t = "
                                   : "is within time.step_limit_margin of the step limit "
                                     "measured at t = ";
    const std::string key = std::string(fixed   ? "time.dt"
                                        : stick ? "time.adaptive.dt_stick"
                                                : "time.adaptive.dt_max") +
                            " = " + number(dt) + " " + kind;
    for (const std::string& w : warnings)
        if (w.rfind(key, 0) == 0) return "";
    return key + number(s.time, 10) + " (step " + std::to_string(s.step) +
           ") on the lattice as loaded then: 2/omega_max = " + number(limit) +
           (above ? "; velocity Verlet is unstable above it: expect a blow-up"
                  : "; shear lowers it as the blocks load: expect a blow-up if it falls below "
                    "the step");
}

std::string with_step_limit_warnings(const std::string& failure,
                                     const std::vector<std::string>& warnings) {
    std::string msg = failure;
    for (const std::string& w : warnings)
        if (w.find("step limit") != std::string::npos) msg += "; warned before: " + w;
    return msg;
}

}  // namespace lsm::io
