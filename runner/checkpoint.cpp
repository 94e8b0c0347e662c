#include "checkpoint.hpp"

#include <H5Cpp.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>

#include "lsm/digest.hpp"
#include "summary.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

template <class T>
const H5::PredType& h5type() {
    if constexpr (std::is_same_v<T, double>)
        return H5::PredType::NATIVE_DOUBLE;
    else if constexpr (std::is_same_v<T, std::int64_t>)
        return H5::PredType::NATIVE_INT64;
    else if constexpr (std::is_same_v<T, std::uint64_t>)
        return H5::PredType::NATIVE_UINT64;
    else
        return H5::PredType::NATIVE_UINT8;
}

void string_attr(H5::H5Object& obj, const char* name, const std::string& v) {
    H5::StrType st(H5::PredType::C_S1, H5T_VARIABLE);
    st.setCset(H5T_CSET_UTF8);
    H5::Attribute a = obj.createAttribute(name, st, H5::DataSpace(H5S_SCALAR));
    const char* p = v.c_str();
    a.write(st, &p);
}

std::string read_string_attr(const H5::H5Object& obj, const char* name) {
    if (!obj.attrExists(name)) throw CheckpointError(std::string("missing attribute ") + name);
    H5::Attribute a = obj.openAttribute(name);
    std::string v;
    a.read(a.getStrType(), v);
    return v;
}

template <class T>
void scalar_attr(H5::H5Object& obj, const char* name, const T& v) {
    H5::Attribute a = obj.createAttribute(name, h5type<T>(), H5::DataSpace(H5S_SCALAR));
    a.write(h5type<T>(), &v);
}

template <class T>
T read_scalar_attr(const H5::H5Object& obj, const char* name) {
    if (!obj.attrExists(name)) throw CheckpointError(std::string("missing attribute ") + name);
    T v{};
    obj.openAttribute(name).read(h5type<T>(), &v);
    return v;
}

template <class T>
void write_array(H5::Group& g, const std::string& name, const std::vector<T>& v) {
    const hsize_t dims[1] = {v.size()};
    H5::DataSet d = g.createDataSet(name, h5type<T>(), H5::DataSpace(1, dims));
    if (!v.empty()) d.write(v.data(), h5type<T>());
}

template <class T>
void read_array(const H5::Group& g, const std::string& name, std::vector<T>& v) {
    if (!g.nameExists(name)) throw CheckpointError("missing dataset " + name);
    H5::DataSet d = g.openDataSet(name);
    hsize_t dims[1] = {0};
    H5::DataSpace sp = d.getSpace();
    if (sp.getSimpleExtentNdims() != 1) throw CheckpointError("dataset " + name + " is not 1-D");
    sp.getSimpleExtentDims(dims);
    if (d.getDataType().getSize() != sizeof(T))
        throw CheckpointError("dataset " + name + " has the wrong type");
    v.resize(dims[0]);
    if (!v.empty()) d.read(v.data(), h5type<T>());
}

struct StateWriter {
    H5::Group& g;
    template <class T>
    void scalar(std::string_view name, T& v) {  // a fixed-layout struct or a number, as bytes
        std::vector<std::uint8_t> bytes(sizeof v);
        std::memcpy(bytes.data(), &v, sizeof v);
        write_array(g, std::string(name), bytes);
    }
    template <class T>
    void array(std::string_view name, std::vector<T>& v) {
        write_array(g, std::string(name), v);
    }
};

struct StateReader {
    const H5::Group& g;
    template <class T>
    void scalar(std::string_view name, T& v) {
        std::vector<std::uint8_t> bytes;
        read_array(g, std::string(name), bytes);
        if (bytes.size() != sizeof v)
            throw CheckpointError("field " + std::string(name) + " has the wrong size");
        std::memcpy(&v, bytes.data(), sizeof v);
    }
    template <class T>
    void array(std::string_view name, std::vector<T>& v) {
        read_array(g, std::string(name), v);
    }
};

// Digest of the runner progress: series columns, cursor, counters, warnings.
std::string progress_digest(const RunProgress& p, const Observables& obs) {
    std::string buf;
    auto put = [&](const void* d, std::size_t n) { buf.append(static_cast<const char*>(d), n); };
    put(&obs, sizeof obs);
    for (const auto& col : p.series.data) {
        const std::uint64_t n = col.size();
        put(&n, sizeof n);
        put(col.data(), col.size() * sizeof(double));
    }
    put(&p.next_sample, sizeof p.next_sample);
    put(&p.resumes, sizeof p.resumes);
    put(&p.resumed_from_step, sizeof p.resumed_from_step);
    for (const auto& w : p.warnings) buf += w + '\n';
    return sha256_hex(buf);
}

// HDF5 builds every file in memory (the core driver, no backing store) and hands over its
// bytes; write_file_atomic alone touches the disk. A full disk or a failing device is then an
// ordinary write error with a clean exit, not an HDF5 handle that cannot close (libhdf5 1.10
// crashed at exit after a failed H5Fflush on a full disk: docs/RELIABILITY.md).
H5::FileAccPropList in_memory_access() {
    H5::FileAccPropList fapl;
    fapl.setCore(1u << 20, /*backing_store=*/false);
    return fapl;
}

// Core-driver files are named, and opening a memory image under the name of a file on disk
// fails ("file already exists"): each image gets a name of its own.
std::string image_name() {
    static int serial = 0;
    return "lsm-memory-image-" + std::to_string(++serial);
}

template <class F>
std::string h5_image(F&& fill) {
    H5::H5File file(image_name(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT,
                    in_memory_access());
    fill(file);
    file.flush(H5F_SCOPE_GLOBAL);
    const ssize_t n = H5Fget_file_image(file.getId(), nullptr, 0);
    if (n < 0) throw std::runtime_error("H5Fget_file_image failed");
    std::string image(static_cast<std::size_t>(n), '\0');
    if (H5Fget_file_image(file.getId(), image.data(), image.size()) != n)
        throw std::runtime_error("H5Fget_file_image failed");
    file.close();
    return image;
}

// Opens the HDF5 file whose bytes are `image` (already read and, for checkpoints, checked):
// the library never opens the path itself, so it cannot block on it or see other bytes.
H5::H5File open_image(const std::string& image) {
    H5::FileAccPropList fapl = in_memory_access();
    if (H5Pset_file_image(fapl.getId(), const_cast<char*>(image.data()), image.size()) < 0)
        throw CheckpointError("H5Pset_file_image failed");
    return H5::H5File(image_name(), H5F_ACC_RDONLY, H5::FileCreatPropList::DEFAULT, fapl);
}

// Builds an HDF5 file with `fill` and writes it to `path` atomically. With `checksum`, also
// writes `path`.sha256: the SHA-256 of the whole file, so that a reader can refuse a damaged or
// truncated file before the HDF5 library parses any of it (libhdf5 1.10 reads out of bounds on
// some damaged files: found by fuzzing, docs/RELIABILITY.md). The checksum is renamed into
// place after the file: a crash between the two renames leaves a file without its checksum,
// which readers refuse, never a checksum naming a partial file.
template <class F>
void write_h5_atomic(const std::string& path, F&& fill, bool checksum = false) {
    H5::Exception::dontPrint();
    std::string image;
    try {
        image = h5_image(fill);
    } catch (const H5::Exception& e) {
        throw OutputError("cannot write " + path + ": HDF5: " + e.getDetailMsg());
    } catch (const std::runtime_error& e) {
        throw OutputError("cannot write " + path + ": " + e.what());
    }
    write_file_atomic(path, image);
    if (checksum) write_file_atomic(checksum_path(path), sha256_hex(image) + "\n");
}

// Checkpoints and snapshots are read whole; none comes near this (a 16.8 M-particle State is
// about 3 GB).
constexpr std::uintmax_t kMaxH5Bytes = std::uintmax_t{64} << 30;

}  // namespace

void write_checkpoint(const std::string& path, const State& state, const Observables& obs,
                      const RunProgress& progress, const std::string& scenario_text,
                      const nlohmann::json& resolved, const std::string& scenario_sha256) {
    write_h5_atomic(
        path,
        [&](H5::H5File& file) {
            H5::Group root = file.openGroup("/");
            string_attr(root, "format", "lsm-checkpoint");
            scalar_attr<std::int64_t>(root, "format_version", kCheckpointFormatVersion);
            scalar_attr<std::int64_t>(root, "state_layout_version", kStateLayoutVersion);
            string_attr(root, "code_version", LSM_VERSION);
            string_attr(root, "scenario_text", scenario_text);
            string_attr(root, "scenario_resolved", resolved.dump());
            string_attr(root, "scenario_sha256", scenario_sha256);
            scalar_attr<std::int64_t>(root, "step", state.step);
            scalar_attr<double>(root, "time", state.time);
            string_attr(root, "state_digest", state_digest(state));
            string_attr(root, "progress_digest", progress_digest(progress, obs));

            H5::Group g = file.createGroup("/state");
            for_each_state_field(const_cast<State&>(state), StateWriter{g});

            H5::Group r = file.createGroup("/progress");
            Observables o = obs;
            StateWriter{r}.scalar("observables", o);
            scalar_attr<double>(r, "next_sample", progress.next_sample);
            scalar_attr<std::int64_t>(r, "resumes", progress.resumes);
            scalar_attr<std::int64_t>(r, "resumed_from_step", progress.resumed_from_step);
            nlohmann::json w = progress.warnings;
            string_attr(r, "warnings", w.dump());
            H5::Group sg = r.createGroup("series");
            const auto& cols = Series::columns();
            for (std::size_t k = 0; k < cols.size(); ++k)
                write_array(sg, cols[k], progress.series.data[k]);
        },
        /*checksum=*/true);
}

std::string checksum_path(const std::string& checkpoint_path) {
    return checkpoint_path + ".sha256";
}

CheckpointData read_checkpoint(const std::string& path) {
    H5::Exception::dontPrint();
    CheckpointData c;
    try {
        // The whole file must match its checksum before HDF5 parses a byte of it.
        std::string expected, bytes;
        try {
            const std::string sum = read_regular_file(checksum_path(path), 4096);
            expected = sum.substr(0, sum.find_first_of(" \n"));
        } catch (const ReadError& e) {
            throw CheckpointError(std::string("no valid checksum file (incomplete write): ") +
                                  e.what());
        }
        if (expected.size() != 64)
            throw CheckpointError("no valid checksum file " + checksum_path(path) +
                                  " (incomplete write)");
        try {
            bytes = read_regular_file(path, kMaxH5Bytes);
        } catch (const ReadError& e) {
            throw CheckpointError(e.what());
        }
        if (sha256_hex(bytes) != expected)
            throw CheckpointError("file checksum mismatch (damaged or truncated file)");
        if (bytes.compare(0, 8, "\x89HDF\r\n\x1a\n") != 0)
            throw CheckpointError("not an HDF5 file (truncated or damaged)");
        H5::H5File file = open_image(bytes);
        H5::Group root = file.openGroup("/");
        if (read_string_attr(root, "format") != "lsm-checkpoint")
            throw CheckpointError("not an lsm checkpoint");
        if (read_scalar_attr<std::int64_t>(root, "format_version") != kCheckpointFormatVersion)
            throw CheckpointError("checkpoint format version differs from this program's");
        if (read_scalar_attr<std::int64_t>(root, "state_layout_version") != kStateLayoutVersion)
            throw CheckpointError("State layout version differs from this program's");
        c.code_version = read_string_attr(root, "code_version");
        c.scenario_sha256 = read_string_attr(root, "scenario_sha256");
        c.resolved = nlohmann::json::parse(read_string_attr(root, "scenario_resolved"));
        H5::Group g = file.openGroup("/state");
        for_each_state_field(c.state, StateReader{g});
        H5::Group r = file.openGroup("/progress");
        StateReader{r}.scalar("observables", c.observables);
        c.progress.next_sample = read_scalar_attr<double>(r, "next_sample");
        c.progress.resumes = read_scalar_attr<std::int64_t>(r, "resumes");
        c.progress.resumed_from_step = read_scalar_attr<std::int64_t>(r, "resumed_from_step");
        c.progress.warnings =
            nlohmann::json::parse(read_string_attr(r, "warnings")).get<std::vector<std::string>>();
        H5::Group sg = r.openGroup("series");
        const auto& cols = Series::columns();
        for (std::size_t k = 0; k < cols.size(); ++k)
            read_array(sg, cols[k], c.progress.series.data[k]);
        for (const auto& col : c.progress.series.data)
            if (col.size() != c.progress.series.size())
                throw CheckpointError("series columns differ in length");
        if (state_digest(c.state) != read_string_attr(root, "state_digest"))
            throw CheckpointError("State digest mismatch (damaged file)");
        if (progress_digest(c.progress, c.observables) != read_string_attr(root, "progress_digest"))
            throw CheckpointError("progress digest mismatch (damaged file)");
        if (c.state.step != read_scalar_attr<std::int64_t>(root, "step"))
            throw CheckpointError("step attribute disagrees with the State");
    } catch (const H5::Exception& e) {
        throw CheckpointError("HDF5: " + e.getDetailMsg());
    } catch (const nlohmann::json::exception& e) {
        throw CheckpointError(std::string("bad metadata: ") + e.what());
    }
    return c;
}

void write_series_h5(const std::string& path, const Series& series) {
    write_h5_atomic(path, [&](H5::H5File& file) {
        H5::Group g = file.createGroup("/timeseries");
        const auto& cols = Series::columns();
        const hsize_t n = series.size();
        for (std::size_t k = 0; k < cols.size(); ++k) {
            const hsize_t dims[1] = {n}, maxdims[1] = {H5S_UNLIMITED}, chunk[1] = {1024};
            H5::DSetCreatPropList pl;
            pl.setChunk(1, chunk);
            pl.setShuffle();
            pl.setDeflate(4);
            H5::DataSet d = g.createDataSet(cols[k], H5::PredType::NATIVE_DOUBLE,
                                            H5::DataSpace(1, dims, maxdims), pl);
            if (n) d.write(series.data[k].data(), H5::PredType::NATIVE_DOUBLE);
        }
        H5::Group root = file.openGroup("/");
        string_attr(root, "format", "lsm-timeseries");
        scalar_attr<std::int64_t>(root, "format_version", 1);
    });
}

void write_snapshot(const std::string& path, const Model& m, const State& s) {
    const auto n = static_cast<std::size_t>(m.n);
    std::vector<double> pos(3 * n), vel(3 * n), speed(n);
    std::vector<std::uint8_t> kind(n), broken(n, 0), region(n);
    for (std::size_t p = 0; p < n; ++p) {
        pos[3 * p] = s.x[p];
        pos[3 * p + 1] = s.z[p];
        vel[3 * p] = s.vx[p];
        vel[3 * p + 1] = s.vz[p];
        speed[p] = std::sqrt(s.vx[p] * s.vx[p] + s.vz[p] * s.vz[p]);
        kind[p] = static_cast<std::uint8_t>(m.kind[p]);
        region[p] = static_cast<std::uint8_t>(m.region[p]);
    }
    for (std::size_t b = 0; b < m.bonds.size(); ++b)
        if (s.bond_broken[b]) {
            ++broken[static_cast<std::size_t>(m.bonds[b].i)];
            ++broken[static_cast<std::size_t>(m.bonds[b].j)];
        }
    write_h5_atomic(path, [&](H5::H5File& file) {
        H5::Group root = file.openGroup("/");
        string_attr(root, "format", "lsm-snapshot");
        scalar_attr<double>(root, "time", s.time);
        scalar_attr<std::int64_t>(root, "step", s.step);
        const hsize_t d2[2] = {n, 3}, d1[1] = {n};
        file.createDataSet("positions", H5::PredType::NATIVE_DOUBLE, H5::DataSpace(2, d2))
            .write(pos.data(), H5::PredType::NATIVE_DOUBLE);
        file.createDataSet("velocity", H5::PredType::NATIVE_DOUBLE, H5::DataSpace(2, d2))
            .write(vel.data(), H5::PredType::NATIVE_DOUBLE);
        file.createDataSet("speed", H5::PredType::NATIVE_DOUBLE, H5::DataSpace(1, d1))
            .write(speed.data(), H5::PredType::NATIVE_DOUBLE);
        file.createDataSet("heat", H5::PredType::NATIVE_DOUBLE, H5::DataSpace(1, d1))
            .write(s.heat.data(), H5::PredType::NATIVE_DOUBLE);
        file.createDataSet("kind", H5::PredType::NATIVE_UINT8, H5::DataSpace(1, d1))
            .write(kind.data(), H5::PredType::NATIVE_UINT8);
        file.createDataSet("broken_bonds", H5::PredType::NATIVE_UINT8, H5::DataSpace(1, d1))
            .write(broken.data(), H5::PredType::NATIVE_UINT8);
        // 0 lower block, 1 gouge, 2 upper block; grain index in the gouge, -1 elsewhere.
        file.createDataSet("region", H5::PredType::NATIVE_UINT8, H5::DataSpace(1, d1))
            .write(region.data(), H5::PredType::NATIVE_UINT8);
        file.createDataSet("grain", H5::PredType::NATIVE_INT32, H5::DataSpace(1, d1))
            .write(m.grain.data(), H5::PredType::NATIVE_INT32);
    });
}

void write_xdmf_index(const std::string& out_dir) {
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
    std::sort(files.begin(), files.end());
    H5::Exception::dontPrint();
    std::string x =
        "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
        "  <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    for (const fs::path& f : files) {
        double t = 0.0;
        hsize_t n = 0;
        try {
            H5::H5File file = open_image(read_regular_file(f.string(), kMaxH5Bytes));
            t = read_scalar_attr<double>(file.openGroup("/"), "time");
            hsize_t dims[2] = {0, 0};
            file.openDataSet("positions").getSpace().getSimpleExtentDims(dims);
            n = dims[0];
        } catch (const std::exception&) {
            continue;  // not a complete snapshot: leave it out of the index
        } catch (const H5::Exception&) {
            continue;
        }
        const std::string rel = "snapshots/" + f.filename().string();
        const std::string N = std::to_string(n);
        char tbuf[64];
        std::snprintf(tbuf, sizeof tbuf, "%.17g", t);
        auto item = [&](const char* ds, const char* dims, const char* type, int prec) {
            return std::string("<DataItem Dimensions=\"") + dims + "\" NumberType=\"" + type +
                   "\" Precision=\"" + std::to_string(prec) + "\" Format=\"HDF\">" + rel + ":/" +
                   ds + "</DataItem>";
        };
        const std::string n3 = N + " 3";
        x += "   <Grid Name=\"" + f.stem().string() + "\" GridType=\"Uniform\">\n";
        x += std::string("    <Time Value=\"") + tbuf + "\"/>\n";
        x += "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" + N + "\"/>\n";
        x += "    <Geometry GeometryType=\"XYZ\">" + item("positions", n3.c_str(), "Float", 8) +
             "</Geometry>\n";
        x += "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">" +
             item("velocity", n3.c_str(), "Float", 8) + "</Attribute>\n";
        x += "    <Attribute Name=\"speed\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("speed", N.c_str(), "Float", 8) + "</Attribute>\n";
        x += "    <Attribute Name=\"heat\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("heat", N.c_str(), "Float", 8) + "</Attribute>\n";
        x += "    <Attribute Name=\"kind\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("kind", N.c_str(), "UChar", 1) + "</Attribute>\n";
        x += "    <Attribute Name=\"broken_bonds\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("broken_bonds", N.c_str(), "UChar", 1) + "</Attribute>\n";
        x += "    <Attribute Name=\"region\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("region", N.c_str(), "UChar", 1) + "</Attribute>\n";
        x += "    <Attribute Name=\"grain\" AttributeType=\"Scalar\" Center=\"Node\">" +
             item("grain", N.c_str(), "Int", 4) + "</Attribute>\n";
        x += "   </Grid>\n";
    }
    x += "  </Grid>\n </Domain>\n</Xdmf>\n";
    write_file_atomic((fs::path(out_dir) / "snapshots.xdmf").string(), x);
}

}  // namespace lsm::io
