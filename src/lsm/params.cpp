#include "lsm/params.hpp"

#include <algorithm>
#include <cmath>

namespace lsm {

double normal_force_from_mpa(double sigma_n_mpa, double rho_kg_m3, double vp_km_s) {
    const double sigma_pa = sigma_n_mpa * 1.0e6;
    const double vp_m_s = vp_km_s * 1.0e3;
    const double r0 = 1.0;
    return 9.0 / (4.0 * std::sqrt(3.0)) * sigma_pa / (rho_kg_m3 * vp_m_s * vp_m_s) * r0;
}

namespace {

// Segment k's own values, unset ones taken from the segment before (k = -1: the constant
// loading keys).
struct SegmentValues {
    double v = 0.0, sigma = 0.0;
};
SegmentValues values_of(const LoadingParams& l, std::size_t k) {
    SegmentValues s{l.plate_speed_vp, l.sigma_n_mpa};
    for (std::size_t i = 0; i <= k && i < l.schedule.size(); ++i) {
        if (!std::isnan(l.schedule[i].plate_speed_vp)) s.v = l.schedule[i].plate_speed_vp;
        if (!std::isnan(l.schedule[i].sigma_n_mpa)) s.sigma = l.schedule[i].sigma_n_mpa;
    }
    return s;
}

}  // namespace

double segment_start(const LoadingParams& l, std::size_t k) {
    double t = 0.0;
    for (std::size_t i = 0; i < k && i < l.schedule.size(); ++i) t += l.schedule[i].duration;
    return t;
}

LoadAt load_at(const LoadingParams& l, double t) {
    LoadAt a{l.plate_speed_vp, l.sigma_n_mpa, 0, 1.0};
    if (l.schedule.empty()) return a;
    // One walk to the segment t lies in (the last whose start is at or before t), with the
    // values in force and the last non-zero speed's sign on the way.
    SegmentValues cur{l.plate_speed_vp, l.sigma_n_mpa}, prev = cur;
    double start = 0.0, t_k = 0.0, direction = 1.0;
    for (std::size_t i = 0; i < l.schedule.size() && (i == 0 || start <= t); ++i) {
        prev = cur;
        const LoadSegment& g = l.schedule[i];
        if (!std::isnan(g.plate_speed_vp)) cur.v = g.plate_speed_vp;
        if (!std::isnan(g.sigma_n_mpa)) cur.sigma = g.sigma_n_mpa;
        if (cur.v != 0.0) direction = cur.v < 0.0 ? -1.0 : 1.0;
        a.segment = static_cast<int>(i);
        t_k = start;
        start += g.duration;
    }
    a.plate_speed_vp = cur.v;
    a.sigma_n_mpa = cur.sigma;
    if (a.segment > 0 && t - t_k < l.schedule_ramp) {  // linear from the previous segment's
        const double u = (t - t_k) / l.schedule_ramp;
        a.plate_speed_vp = prev.v + (cur.v - prev.v) * u;
        a.sigma_n_mpa = prev.sigma + (cur.sigma - prev.sigma) * u;
        // Still moving in the previous segment's sense while the speed ramps through 0.
        if (a.plate_speed_vp != 0.0) direction = a.plate_speed_vp < 0.0 ? -1.0 : 1.0;
    }
    a.direction = direction;
    return a;
}

double load_point_displacement(const LoadingParams& l, double t) {
    if (l.schedule.empty()) return l.plate_speed_vp * t;
    // Segment by segment (as load_at walks them): within segment i >= 1, V goes linearly from
    // the previous values to its own over the ramp, then holds; the last one lasts for ever.
    SegmentValues cur{l.plate_speed_vp, l.sigma_n_mpa}, prev = cur;
    double u = 0.0, start = 0.0;
    for (std::size_t i = 0; i < l.schedule.size() && start < t; ++i) {
        prev = cur;
        const LoadSegment& g = l.schedule[i];
        if (!std::isnan(g.plate_speed_vp)) cur.v = g.plate_speed_vp;
        const bool last = i + 1 == l.schedule.size();
        const double end = last ? t : std::min(t, start + g.duration);
        double len = end - start;  // of this segment before t
        if (i > 0 && l.schedule_ramp > 0.0) {
            const double a = std::min(len, l.schedule_ramp);  // the part of the ramp before t
            u += a * prev.v + (cur.v - prev.v) * a * a / (2.0 * l.schedule_ramp);
            len -= a;
        }
        u += len * cur.v;
        start += g.duration;
    }
    return u;
}

LoadAt segment_load(const LoadingParams& l, std::size_t k) {
    const SegmentValues v = values_of(l, k);
    LoadAt a{v.v, v.sigma, static_cast<int>(k), 1.0};
    for (std::size_t i = k + 1; i-- > 0;) {  // the last non-zero speed up to segment k
        const double vi = values_of(l, i).v;
        if (vi != 0.0) {
            a.direction = vi < 0.0 ? -1.0 : 1.0;
            break;
        }
    }
    return a;
}

double largest_speed_vp(const LoadingParams& l) {
    double v = std::abs(l.plate_speed_vp);
    if (!l.schedule.empty()) v = 0.0;
    for (std::size_t k = 0; k < l.schedule.size(); ++k)
        v = std::max(v, std::abs(values_of(l, k).v));
    return v;
}

double smallest_sigma_n_mpa(const LoadingParams& l) {
    double s = l.sigma_n_mpa;
    for (std::size_t k = 0; k < l.schedule.size(); ++k) {
        const double sk = values_of(l, k).sigma;
        s = k == 0 ? sk : std::min(s, sk);
    }
    return s;
}

const char* to_string(FrictionMethod m) {
    switch (m) {
        case FrictionMethod::none:
            return "none";
        case FrictionMethod::iterative:
            return "iterative";
        case FrictionMethod::cundall:
            return "cundall";
        case FrictionMethod::lsm:
            return "lsm";
    }
    return "?";
}

const char* to_string(LoadMode m) {
    return m == LoadMode::independent ? "independent" : "symmetric";
}

const char* to_string(DtRule r) {
    switch (r) {
        case DtRule::paper:
            return "paper";
        case DtRule::predictive:
            return "predictive";
    }
    return "?";
}

const char* to_string(DtPolicy p) {
    switch (p) {
        case DtPolicy::fixed:
            return "fixed";
        case DtPolicy::adaptive:
            return "adaptive";
    }
    return "?";
}

}  // namespace lsm
