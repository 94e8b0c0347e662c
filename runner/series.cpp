#include "series.hpp"

#include <sstream>
#include <stdexcept>

#include "h5.hpp"

namespace lsm::io {

namespace {

double count(std::int64_t n) {
    return static_cast<double>(n);
}

}  // namespace

const std::vector<SeriesColumn>& series_columns() {
    // clang-format off
    static const std::vector<SeriesColumn> c = {
        {"t", "model time", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.time; }},
        {"dt", "model time", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.dt; }},
        {"mu_f", "1 (Eq. 95)", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.mu_f; }},
        {"plate_normal", "force per plate particle", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.plate_normal; }},
        {"plate_shear", "force per plate particle", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.plate_shear; }},
        {"E_ke", "energy (Eq. 68)", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.E_ke; }},
        {"E_p", "energy (Eq. 69)", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.E_p; }},
        {"E_f", "energy (fracture)", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.E_f; }},
        {"E_v", "energy (viscous)", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.E_v; }},
        {"E_h", "energy (Eqs. 75-77)", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.E_h; }},
        {"E_h_neg", "energy", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.E_h_neg; }},
        {"W_ext", "energy (plate work)", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.W_ext(); }},
        {"E_th", "energy (Eq. 96)", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.E_th; }},
        {"energy_error", "1 (docs/MODEL.md, Energy ledger)", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.energy_error; }},
        {"vmax", "velocity", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.vmax; }},
        {"top_z", "r0", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.top_z; }},
        {"bottom_z", "r0", [](const Observables& o, const Ledger&, const ContactMotion&) { return o.bottom_z; }},
        {"contacts", "count", [](const Observables& o, const Ledger&, const ContactMotion&) { return count(o.contacts); }},
        {"bonds_broken", "count", [](const Observables&, const Ledger& L, const ContactMotion&) { return count(L.bonds_broken); }},
        {"fault_slip", "r0", [](const Observables&, const Ledger& L, const ContactMotion&) { return L.fault_slip; }},
        // The grains' contact split so far (grains.hpp): a window's rolling share is
        // 1 - (its grain_slip_heat increase) / (its grain_centre_heat increase).
        {"grain_slip_heat", "energy (sum M a_d |w| dt)", [](const Observables&, const Ledger&, const ContactMotion& g) { return g.slip_heat; }},
        {"grain_centre_heat", "energy (sum M a_d |u| dt)", [](const Observables&, const Ledger&, const ContactMotion& g) { return g.centre_heat; }},
    };
    // clang-format on
    return c;
}

const std::vector<std::string>& Series::columns() {
    static const std::vector<std::string> names = [] {
        std::vector<std::string> v;
        for (const SeriesColumn& c : series_columns()) v.push_back(c.name);
        return v;
    }();
    return names;
}

void Series::append(const Simulation& sim, const ContactMotion& grains) {
    const auto& cols = series_columns();
    for (std::size_t k = 0; k < cols.size(); ++k)
        data[k].push_back(cols[k].value(sim.observables(), sim.state().ledger, grains));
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

void write_series_h5(const std::string& path, const Series& series) {
    write_h5_atomic(path, [&](H5::H5File& file) {
        H5::Group g = create_group(file, "/timeseries");
        const hsize_t n = series.size();
        for (std::size_t k = 0; k < series_columns().size(); ++k) {
            const hsize_t dims[1] = {n}, maxdims[1] = {H5S_UNLIMITED}, chunk[1] = {1024};
            H5::DSetCreatPropList pl = untimed_dataset();
            pl.setChunk(1, chunk);
            pl.setShuffle();
            pl.setDeflate(4);
            H5::DataSet d = g.createDataSet(series_columns()[k].name, H5::PredType::NATIVE_DOUBLE,
                                            H5::DataSpace(1, dims, maxdims), pl);
            if (n) d.write(series.data[k].data(), H5::PredType::NATIVE_DOUBLE);
        }
        H5::Group root = file.openGroup("/");
        string_attr(root, "format", "lsm-timeseries");
        scalar_attr<std::int64_t>(root, "format_version", 1);
    });
}

}  // namespace lsm::io
