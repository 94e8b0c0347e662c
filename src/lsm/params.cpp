#include "lsm/params.hpp"

#include <cmath>

namespace lsm {

double normal_force_from_mpa(double sigma_n_mpa, double rho_kg_m3, double vp_km_s) {
    const double sigma_pa = sigma_n_mpa * 1.0e6;
    const double vp_m_s = vp_km_s * 1.0e3;
    const double r0 = 1.0;
    return 9.0 / (4.0 * std::sqrt(3.0)) * sigma_pa / (rho_kg_m3 * vp_m_s * vp_m_s) * r0;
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
