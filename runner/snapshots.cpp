#include "snapshots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <vector>

#include "files.hpp"
#include "h5.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

// One dataset's values, in the member its type names.
struct SnapshotColumn {
    std::vector<double> f64;
    std::vector<std::uint8_t> u8;
    std::vector<std::int32_t> i32;
};

enum class ValueType { f64, u8, i32 };

// What a snapshot is made of.
struct Source {
    const Model& m;
    const State& s;
    const SnapshotGrains& g;
};

void per_particle_or_nan(const Source& src, const std::vector<double>& v, SnapshotColumn& c) {
    if (v.size() == static_cast<std::size_t>(src.m.n))
        c.f64 = v;
    else
        c.f64.assign(static_cast<std::size_t>(src.m.n), std::numeric_limits<double>::quiet_NaN());
}

struct SnapshotField {
    const char* name;
    const char* xdmf;  // "Geometry", or the XDMF AttributeType of a node attribute
    int components;    // 1, or 3 for (x, y = z, 0) triples
    ValueType type;
    void (*fill)(const Source&, SnapshotColumn&);
};

void xz_triples(const std::vector<double>& x, const std::vector<double>& z,
                std::vector<double>& out) {
    out.assign(3 * x.size(), 0.0);
    for (std::size_t p = 0; p < x.size(); ++p) {
        out[3 * p] = x[p];
        out[3 * p + 1] = z[p];
    }
}

// The table: what a snapshot holds, in file and index order (table-like, one row per dataset).
const SnapshotField kFields[] = {
    // One vertex cell per particle, listed explicitly: readers that build cells from the
    // topology (ParaView's Xdmf3 reader, meshio) show nothing without it.
    {"connectivity", "Topology", 1, ValueType::i32,
     [](const Source& src, SnapshotColumn& c) {
         const Model& m = src.m;
         c.i32.resize(static_cast<std::size_t>(m.n));
         for (std::int32_t p = 0; p < m.n; ++p) c.i32[static_cast<std::size_t>(p)] = p;
     }},
    {"positions", "Geometry", 3, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) { xz_triples(src.s.x, src.s.z, c.f64); }},
    {"velocity", "Vector", 3, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) { xz_triples(src.s.vx, src.s.vz, c.f64); }},
    {"speed", "Scalar", 1, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) {
         const State& s = src.s;
         c.f64.resize(s.vx.size());
         for (std::size_t p = 0; p < s.vx.size(); ++p)
             c.f64[p] = std::sqrt(s.vx[p] * s.vx[p] + s.vz[p] * s.vz[p]);
     }},
    // Particles are discs of diameter r0 (the bond rest length): radius for glyphs.
    {"radius", "Scalar", 1, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) {
         const Model& m = src.m;
         c.f64.assign(static_cast<std::size_t>(m.n), 0.5 * m.r0);
     }},
    {"heat", "Scalar", 1, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) { c.f64 = src.s.heat; }},
    {"kind", "Scalar", 1, ValueType::u8,
     [](const Source& src, SnapshotColumn& c) {
         const Model& m = src.m;
         c.u8.resize(m.kind.size());
         for (std::size_t p = 0; p < m.kind.size(); ++p)
             c.u8[p] = static_cast<std::uint8_t>(m.kind[p]);
     }},
    {"broken_bonds", "Scalar", 1, ValueType::u8,
     [](const Source& src, SnapshotColumn& c) {
         const Model& m = src.m;
         const State& s = src.s;
         c.u8.assign(static_cast<std::size_t>(m.n), 0);
         for (std::size_t b = 0; b < m.bonds.size(); ++b)
             if (s.bond_broken[b]) {
                 ++c.u8[static_cast<std::size_t>(m.bonds[b].i)];
                 ++c.u8[static_cast<std::size_t>(m.bonds[b].j)];
             }
     }},
    // 0 lower block, 1 gouge, 2 upper block; grain index in the gouge, -1 elsewhere.
    {"region", "Scalar", 1, ValueType::u8,
     [](const Source& src, SnapshotColumn& c) {
         const Model& m = src.m;
         c.u8.resize(m.region.size());
         for (std::size_t p = 0; p < m.region.size(); ++p)
             c.u8[p] = static_cast<std::uint8_t>(m.region[p]);
     }},
    {"grain", "Scalar", 1, ValueType::i32,
     [](const Source& src, SnapshotColumn& c) { c.i32 = src.m.grain; }},
    // The grain's cumulative rotation (rad, counter-clockwise in x-z, least squares against its
    // built shape) and angular velocity; NaN outside grains of two particles or more.
    {"grain_rotation", "Scalar", 1, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) { per_particle_or_nan(src, src.g.rotation, c); }},
    {"grain_angular_velocity", "Scalar", 1, ValueType::f64,
     [](const Source& src, SnapshotColumn& c) { per_particle_or_nan(src, src.g.omega, c); }},
};

const H5::PredType& h5_type_of(ValueType t) {
    switch (t) {
        case ValueType::u8:
            return H5::PredType::NATIVE_UINT8;
        case ValueType::i32:
            return H5::PredType::NATIVE_INT32;
        case ValueType::f64:
            break;
    }
    return H5::PredType::NATIVE_DOUBLE;
}

std::string xdmf_item(const SnapshotField& f, const std::string& rel, hsize_t n) {
    static const char* number[] = {"Float", "UChar", "Int"};
    static const int precision[] = {8, 1, 4};
    const auto t = static_cast<int>(f.type);
    const std::string dims = std::to_string(n) + (f.components == 3 ? " 3" : "");
    return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + number[t] + "\" Precision=\"" +
           std::to_string(precision[t]) + "\" Format=\"HDF\">" + rel + ":/" + f.name +
           "</DataItem>";
}

// The bonds as line cells: each bond's two particles, whether it is broken, and its r_break
// class. A bond across the periodic x boundary would be drawn across the whole lattice: those
// are left out of the drawing (they are in the State, not lost).
struct BondCells {
    std::vector<std::int32_t> ends;  // 2 per cell
    std::vector<std::uint8_t> broken, cls;
};

BondCells bond_cells(const Model& m, const State& s) {
    BondCells c;
    for (std::size_t b = 0; b < m.bonds.size(); ++b) {
        const Bond& bond = m.bonds[b];
        const double dx =
            s.x[static_cast<std::size_t>(bond.i)] - s.x[static_cast<std::size_t>(bond.j)];
        if (m.periodic_x && std::abs(dx) > 0.5 * m.length_x) continue;
        c.ends.push_back(bond.i);
        c.ends.push_back(bond.j);
        c.broken.push_back(s.bond_broken[b]);
        c.cls.push_back(bond.break_class);
    }
    return c;
}

std::string bonds_grid(const std::string& rel, const std::string& name, const char* time, hsize_t n,
                       hsize_t cells) {
    const std::string m = std::to_string(cells);
    auto item = [&](const char* ds, const std::string& dims, const char* type, int prec) {
        return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type + "\" Precision=\"" +
               std::to_string(prec) + "\" Format=\"HDF\">" + rel + ":/" + ds + "</DataItem>";
    };
    return "   <Grid Name=\"" + name + "\" GridType=\"Uniform\">\n    <Time Value=\"" + time +
           "\"/>\n    <Topology TopologyType=\"Polyline\" NumberOfElements=\"" + m +
           "\" NodesPerElement=\"2\">" + item("bond_cells", m + " 2", "Int", 4) +
           "</Topology>\n    <Geometry GeometryType=\"XYZ\">" +
           item("positions", std::to_string(n) + " 3", "Float", 8) +
           "</Geometry>\n    <Attribute Name=\"broken\" AttributeType=\"Scalar\" "
           "Center=\"Cell\">" +
           item("bond_broken", m, "UChar", 1) +
           "</Attribute>\n    <Attribute Name=\"r_break_class\" AttributeType=\"Scalar\" "
           "Center=\"Cell\">" +
           item("bond_class", m, "UChar", 1) + "</Attribute>\n   </Grid>\n";
}

// The touching unbonded pairs as line cells, one table row per cell dataset (HDF5 and XDMF
// both read it). Forces are those on the pair's first particle i, model force units (k r0):
// the repulsion k (r0 - r) along e_r (Eq. 6 for r < r0), the friction M f along t = perp(e_r)
// (signed; f the last friction acceleration, docs/MODEL.md, "Units and interactions") and its
// Coulomb limit M a_d (Eq. 10): |friction| < limit holds the pair (static), = limit slides.
constexpr std::uint8_t kNoFrictionState = 255;  // pair state without a friction method

struct ContactCells {
    std::vector<std::int32_t> ends;  // 2 per cell
    std::vector<double> normal, friction, limit;
    std::vector<std::uint8_t> state;  // PairState (0 dynamic, 1 static, 2 stopping, 3 starting,
                                      // 4 bouncing) of the last solve, 255 without friction
};

struct ContactField {
    const char* name;       // HDF5 dataset
    const char* attribute;  // its XDMF attribute (cell data)
    ValueType type;
    const void* (*data)(const ContactCells&);
};

const ContactField kContactFields[] = {
    {"contact_normal_force", "normal_force", ValueType::f64,
     [](const ContactCells& c) { return static_cast<const void*>(c.normal.data()); }},
    {"contact_friction_force", "friction_force", ValueType::f64,
     [](const ContactCells& c) { return static_cast<const void*>(c.friction.data()); }},
    {"contact_friction_limit", "friction_limit", ValueType::f64,
     [](const ContactCells& c) { return static_cast<const void*>(c.limit.data()); }},
    {"contact_state", "state", ValueType::u8,
     [](const ContactCells& c) { return static_cast<const void*>(c.state.data()); }},
};

// Contacts across the periodic x boundary are left out of the drawing, as bonds are
// (`drawn_only`), but not out of /contacts, the complete list an analysis sums over. The
// friction memory is aligned with the contacts (same pairs, same order) whenever a friction
// method runs; otherwise there is no friction.
ContactCells contact_cells(const Model& m, const State& s, const std::vector<Contact>& contacts,
                           bool drawn_only) {
    ContactCells c;
    const bool aligned = s.pairs.key.size() == contacts.size();
    for (std::size_t k = 0; k < contacts.size(); ++k) {
        const Contact& p = contacts[k];
        const double dx = s.x[static_cast<std::size_t>(p.i)] - s.x[static_cast<std::size_t>(p.j)];
        if (drawn_only && m.periodic_x && std::abs(dx) > 0.5 * m.length_x) continue;
        c.ends.push_back(p.i);
        c.ends.push_back(p.j);
        c.normal.push_back(m.k * (m.r0 - p.r));
        c.friction.push_back(aligned ? m.mass * s.pairs.accel[k] : 0.0);
        c.limit.push_back(m.mass * p.a_dyn);
        c.state.push_back(aligned ? s.pairs.state[k] : kNoFrictionState);
    }
    return c;
}

std::string contacts_grid(const std::string& rel, const std::string& name, const char* time,
                          hsize_t n, hsize_t cells) {
    const std::string m = std::to_string(cells);
    auto item = [&](const char* ds, const std::string& dims, const char* type, int prec) {
        return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type + "\" Precision=\"" +
               std::to_string(prec) + "\" Format=\"HDF\">" + rel + ":/" + ds + "</DataItem>";
    };
    std::string g = "   <Grid Name=\"" + name + "\" GridType=\"Uniform\">\n    <Time Value=\"" +
                    time + "\"/>\n    <Topology TopologyType=\"Polyline\" NumberOfElements=\"" + m +
                    "\" NodesPerElement=\"2\">" + item("contact_cells", m + " 2", "Int", 4) +
                    "</Topology>\n    <Geometry GeometryType=\"XYZ\">" +
                    item("positions", std::to_string(n) + " 3", "Float", 8) + "</Geometry>\n";
    for (const ContactField& f : kContactFields) {
        const bool f64 = f.type == ValueType::f64;
        g += std::string("    <Attribute Name=\"") + f.attribute +
             "\" AttributeType=\"Scalar\" Center=\"Cell\">" +
             item(f.name, m, f64 ? "Float" : "UChar", f64 ? 8 : 1) + "</Attribute>\n";
    }
    return g + "   </Grid>\n";
}

}  // namespace

void write_snapshot(const std::string& path, const Model& m, const State& s,
                    const SnapshotGrains& grains, const std::vector<Contact>& contacts) {
    std::vector<SnapshotColumn> cols(std::size(kFields));
    const Source src{m, s, grains};
    for (std::size_t k = 0; k < cols.size(); ++k) kFields[k].fill(src, cols[k]);
    write_h5_atomic(path, [&](H5::H5File& file) {
        H5::Group root = file.openGroup("/");
        string_attr(root, "format", "lsm-snapshot");
        scalar_attr<double>(root, "time", s.time);
        scalar_attr<std::int64_t>(root, "step", s.step);
        const auto n = static_cast<hsize_t>(m.n);
        for (std::size_t k = 0; k < cols.size(); ++k) {
            const SnapshotField& f = kFields[k];
            const hsize_t dims[2] = {n, 3};
            const H5::PredType& type = h5_type_of(f.type);
            H5::DataSet d = file.createDataSet(
                f.name, type, H5::DataSpace(f.components == 3 ? 2 : 1, dims), untimed_dataset());
            const SnapshotColumn& c = cols[k];
            d.write(f.type == ValueType::f64  ? static_cast<const void*>(c.f64.data())
                    : f.type == ValueType::u8 ? static_cast<const void*>(c.u8.data())
                                              : static_cast<const void*>(c.i32.data()),
                    type);
        }
        const BondCells b = bond_cells(m, s);
        const hsize_t cells[2] = {b.broken.size(), 2};
        H5::DataSet ends = file.createDataSet("bond_cells", H5::PredType::NATIVE_INT32,
                                              H5::DataSpace(2, cells), untimed_dataset());
        H5::DataSet broken = file.createDataSet("bond_broken", H5::PredType::NATIVE_UINT8,
                                                H5::DataSpace(1, cells), untimed_dataset());
        H5::DataSet cls = file.createDataSet("bond_class", H5::PredType::NATIVE_UINT8,
                                             H5::DataSpace(1, cells), untimed_dataset());
        if (!b.broken.empty()) {
            ends.write(b.ends.data(), H5::PredType::NATIVE_INT32);
            broken.write(b.broken.data(), H5::PredType::NATIVE_UINT8);
            cls.write(b.cls.data(), H5::PredType::NATIVE_UINT8);
        }
        // The drawing's cells (contact_cells and its attributes), then every contact under
        // /contacts (pairs, normal_force, friction_force, friction_limit, state).
        for (const bool drawn : {true, false}) {
            const ContactCells c = contact_cells(m, s, contacts, drawn);
            H5::Group g = drawn ? root : create_group(file, "/contacts");
            const hsize_t contact_dims[2] = {c.state.size(), 2};
            H5::DataSet pairs =
                g.createDataSet(drawn ? "contact_cells" : "pairs", H5::PredType::NATIVE_INT32,
                                H5::DataSpace(2, contact_dims), untimed_dataset());
            if (!c.state.empty()) pairs.write(c.ends.data(), H5::PredType::NATIVE_INT32);
            for (const ContactField& f : kContactFields) {
                const H5::PredType& type = h5_type_of(f.type);
                H5::DataSet d = g.createDataSet(drawn ? f.name : f.attribute, type,
                                                H5::DataSpace(1, contact_dims), untimed_dataset());
                if (!c.state.empty()) d.write(f.data(c), type);
            }
        }
    });
}

namespace {
// The snapshot files in out_dir/snapshots (snap_*.h5), unsorted.
std::vector<fs::path> snapshot_files(const std::string& out_dir) {
    const fs::path dir = fs::path(out_dir) / "snapshots";
    std::vector<fs::path> files;
    std::error_code ec;
    if (fs::is_directory(dir, ec))
        for (const auto& e : fs::directory_iterator(dir, ec)) {
            const std::string name = e.path().filename().string();
            if (name.rfind("snap_", 0) == 0 && name.size() > 3 &&
                name.substr(name.size() - 3) == ".h5")
                files.push_back(e.path());
        }
    return files;
}
constexpr const char* kXdmfIndexes[] = {"snapshots.xdmf", "snapshot_bonds.xdmf",
                                        "snapshot_contacts.xdmf"};
}  // namespace

void remove_snapshots(const std::string& out_dir) {
    std::error_code ec;
    for (const fs::path& f : snapshot_files(out_dir)) fs::remove(f, ec);
    for (const char* name : kXdmfIndexes) fs::remove(fs::path(out_dir) / name, ec);
}

void write_xdmf_index(const std::string& out_dir) {
    std::vector<fs::path> files = snapshot_files(out_dir);
    std::sort(files.begin(), files.end());  // then by time, below (snap_final.h5 among them)
    H5::Exception::dontPrint();
    const std::string head =
        "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
        "  <Grid Name=\"NAME\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    std::string x = head, xb = head, xc = head;
    x.replace(x.find("NAME"), 4, "particles");
    xb.replace(xb.find("NAME"), 4, "bonds");
    xc.replace(xc.find("NAME"), 4, "contacts");
    struct Entry {
        double t;
        std::int64_t step;
        hsize_t n, bonds, contacts;
        bool has_contacts;
        fs::path file;
    };
    std::vector<Entry> entries;
    for (const fs::path& f : files) {
        try {
            H5::H5File file = open_image(read_regular_file(f.string(), kMaxH5Bytes));
            const H5::Group root = file.openGroup("/");
            Entry e{};
            e.t = read_scalar_attr<double>(root, "time");
            e.step = read_scalar_attr<std::int64_t>(root, "step");
            e.file = f;
            hsize_t dims[2] = {0, 0};
            file.openDataSet("positions").getSpace().getSimpleExtentDims(dims);
            e.n = dims[0];
            file.openDataSet("bond_cells").getSpace().getSimpleExtentDims(dims);
            e.bonds = dims[0];
            if (file.nameExists("contact_cells")) {  // older snapshots have no contacts
                file.openDataSet("contact_cells").getSpace().getSimpleExtentDims(dims);
                e.contacts = dims[0];
                e.has_contacts = true;
            }
            entries.push_back(e);
        } catch (const std::exception&) {
            continue;  // not a complete snapshot: leave it out of the index
        } catch (const H5::Exception&) {
            continue;
        }
    }
    // By time; one entry per step (snap_final.h5 of a resumed run may repeat the last
    // regular snapshot: the regular one, first by name, is kept).
    std::stable_sort(entries.begin(), entries.end(),
                     [](const Entry& a, const Entry& b) { return a.t < b.t; });
    entries.erase(std::unique(entries.begin(), entries.end(),
                              [](const Entry& a, const Entry& b) { return a.step == b.step; }),
                  entries.end());
    for (const Entry& e : entries) {
        const fs::path& f = e.file;
        const double t = e.t;
        const hsize_t n = e.n, bonds = e.bonds;
        const std::string rel = "snapshots/" + f.filename().string();
        char tbuf[64];
        std::snprintf(tbuf, sizeof tbuf, "%.17g", t);
        x += "   <Grid Name=\"" + f.stem().string() + "\" GridType=\"Uniform\">\n";
        x += std::string("    <Time Value=\"") + tbuf + "\"/>\n";
        for (const SnapshotField& fld : kFields) {
            if (std::string(fld.xdmf) == "Topology")
                x += "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" +
                     std::to_string(n) + "\" NodesPerElement=\"1\">" + xdmf_item(fld, rel, n) +
                     "</Topology>\n";
            else if (std::string(fld.xdmf) == "Geometry")
                x += "    <Geometry GeometryType=\"XYZ\">" + xdmf_item(fld, rel, n) +
                     "</Geometry>\n";
            else
                x += std::string("    <Attribute Name=\"") + fld.name + "\" AttributeType=\"" +
                     fld.xdmf + "\" Center=\"Node\">" + xdmf_item(fld, rel, n) + "</Attribute>\n";
        }
        x += "   </Grid>\n";
        xb += bonds_grid(rel, f.stem().string(), tbuf, n, bonds);
        if (e.has_contacts) xc += contacts_grid(rel, f.stem().string(), tbuf, n, e.contacts);
    }
    const std::string tail = "  </Grid>\n </Domain>\n</Xdmf>\n";
    write_file_atomic((fs::path(out_dir) / kXdmfIndexes[0]).string(), x + tail);
    // The bonds of the same snapshots, as line cells over the same points.
    write_file_atomic((fs::path(out_dir) / kXdmfIndexes[1]).string(), xb + tail);
    // The touching unbonded pairs of the same snapshots, as line cells over the same points.
    write_file_atomic((fs::path(out_dir) / kXdmfIndexes[2]).string(), xc + tail);
}

}  // namespace lsm::io
