#include "series.hpp"

#include <sstream>
#include <stdexcept>

namespace lsm::io {

const std::vector<std::string>& Series::columns() {
    static const std::vector<std::string> c = {
        "t",    "dt",    "mu_f",     "plate_normal", "plate_shear",  "E_ke",      "E_p",
        "E_f",  "E_v",   "E_h",      "E_h_neg",      "W_ext",        "E_th",      "energy_error",
        "vmax", "top_z", "bottom_z", "contacts",     "bonds_broken", "fault_slip"};
    return c;
}

void Series::append(const Simulation& sim) {
    const Observables& o = sim.observables();
    const Ledger& L = sim.state().ledger;
    const double row[] = {o.time,
                          o.dt,
                          o.mu_f,
                          o.plate_normal,
                          o.plate_shear,
                          o.E_ke,
                          o.E_p,
                          L.E_f,
                          L.E_v,
                          L.E_h,
                          L.E_h_neg,
                          L.W_ext(),
                          L.E_th,
                          o.energy_error,
                          o.vmax,
                          o.top_z,
                          o.bottom_z,
                          static_cast<double>(o.contacts),
                          static_cast<double>(L.bonds_broken),
                          L.fault_slip};
    static_assert(sizeof(row) / sizeof(row[0]) == 20);
    for (std::size_t k = 0; k < data.size(); ++k) data[k].push_back(row[k]);
}

const std::vector<double>& Series::column(const std::string& name) const {
    const auto& c = columns();
    for (std::size_t k = 0; k < c.size(); ++k)
        if (c[k] == name) return data[k];
    throw std::out_of_range("no series column " + name);
}

std::string Series::csv() const {
    std::ostringstream os;
    os.precision(17);
    const auto& c = columns();
    for (std::size_t k = 0; k < c.size(); ++k) os << (k ? "," : "") << c[k];
    os << '\n';
    for (std::size_t r = 0; r < size(); ++r) {
        for (std::size_t k = 0; k < c.size(); ++k) os << (k ? "," : "") << data[k][r];
        os << '\n';
    }
    return os.str();
}

}  // namespace lsm::io
