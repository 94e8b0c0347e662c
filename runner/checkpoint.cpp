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
#include <new>

#include "files.hpp"
#include "h5.hpp"
#include "lsm/digest.hpp"

namespace lsm::io {

namespace fs = std::filesystem;

namespace {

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

// Digest of the runner progress: series columns, cursor, event detector, grains, counters,
// warnings.
std::string progress_digest(const RunProgress& p, const Observables& obs) {
    std::string buf;
    auto put = [&](const void* d, std::size_t n) { buf.append(static_cast<const char*>(d), n); };
    put(&obs, sizeof obs);
    const EventTracker& tracker = p.events.tracker();
    put(&tracker, sizeof tracker);
    const std::uint64_t n_events = p.events.events().size();
    put(&n_events, sizeof n_events);
    put(p.events.events().data(), n_events * sizeof(SlipEvent));
    const std::uint64_t n_grains = p.grains.turns.size();
    put(&n_grains, sizeof n_grains);
    put(p.grains.turns.data(), n_grains * sizeof(std::int32_t));
    put(&p.grains.motion, sizeof p.grains.motion);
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

// Long text (the scenario, the warnings) as a byte dataset: no heap of the file is followed
// to read it, and its length is the dataset's extent.
void write_text(H5::Group& g, const std::string& name, const std::string& text) {
    write_array(g, name, std::vector<std::uint8_t>(text.begin(), text.end()));
}
std::string read_text(const H5::Group& g, const std::string& name) {
    std::vector<std::uint8_t> bytes;
    read_array(g, name, bytes);
    return std::string(bytes.begin(), bytes.end());
}

}  // namespace

void write_checkpoint(const std::string& path, const State& state, const Observables& obs,
                      const RunProgress& progress, const std::string& scenario_text,
                      const nlohmann::json& resolved, const std::string& scenario_sha256) {
    write_h5_atomic(
        path,
        [&](H5::H5File& file) {
            H5::Group root = file.openGroup("/");
            fixed_string_attr(root, "format", "lsm-checkpoint");
            scalar_attr<std::int64_t>(root, "format_version", kCheckpointFormatVersion);
            scalar_attr<std::int64_t>(root, "state_layout_version", kStateLayoutVersion);
            fixed_string_attr(root, "code_version", LSM_VERSION);
            write_text(root, "scenario_text", scenario_text);
            write_text(root, "scenario_resolved", resolved.dump());
            fixed_string_attr(root, "scenario_sha256", scenario_sha256);
            scalar_attr<std::int64_t>(root, "step", state.step);
            scalar_attr<double>(root, "time", state.time);
            fixed_string_attr(root, "state_digest", state_digest(state));
            fixed_string_attr(root, "progress_digest", progress_digest(progress, obs));

            H5::Group g = create_group(file, "/state");
            for_each_state_field(const_cast<State&>(state), StateWriter{g});

            H5::Group r = create_group(file, "/progress");
            Observables o = obs;
            StateWriter{r}.scalar("observables", o);
            scalar_attr<double>(r, "next_sample", progress.next_sample);
            scalar_attr<std::int64_t>(r, "resumes", progress.resumes);
            scalar_attr<std::int64_t>(r, "resumed_from_step", progress.resumed_from_step);
            H5::Group eg = create_group(r, "events");
            EventTracker tracker = progress.events.tracker();
            StateWriter{eg}.scalar("tracker", tracker);
            const auto& ev = progress.events.events();
            std::vector<std::uint8_t> ev_bytes(ev.size() * sizeof(SlipEvent));
            if (!ev.empty()) std::memcpy(ev_bytes.data(), ev.data(), ev_bytes.size());
            write_array(eg, "catalogue", ev_bytes);
            H5::Group gg = create_group(r, "grains");
            write_array(gg, "turns", progress.grains.turns);
            ContactMotion motion = progress.grains.motion;
            StateWriter{gg}.scalar("contact_motion", motion);
            nlohmann::json w = progress.warnings;
            write_text(r, "warnings", w.dump());
            H5::Group sg = create_group(r, "series");
            const auto& cols = Series::columns();
            for (std::size_t k = 0; k < cols.size(); ++k)
                write_array(sg, cols[k], progress.series.data[k]);
        },
        /*checksum=*/true);
}

CheckpointData read_checkpoint(const std::string& path) {
    H5::Exception::dontPrint();
    CheckpointData c;
    try {
        // (named first: "no valid checksum file" misled for a path that is not a file at all)
        std::error_code ec;
        const auto type = std::filesystem::status(path, ec).type();
        if (type == std::filesystem::file_type::not_found)
            throw CheckpointError(path + ": no such file");
        if (type == std::filesystem::file_type::directory)
            throw CheckpointError(path + ": is a directory, not a checkpoint file");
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
        // The version first: an older format's strings are variable-length, not read at all.
        if (read_scalar_attr<std::int64_t>(root, "format_version") != kCheckpointFormatVersion)
            throw CheckpointError("checkpoint format version differs from this program's");
        if (read_fixed_string_attr(root, "format") != "lsm-checkpoint")
            throw CheckpointError("not an lsm checkpoint");
        if (read_scalar_attr<std::int64_t>(root, "state_layout_version") != kStateLayoutVersion)
            throw CheckpointError("State layout version differs from this program's");
        c.code_version = read_fixed_string_attr(root, "code_version");
        c.scenario_sha256 = read_fixed_string_attr(root, "scenario_sha256");
        c.resolved = nlohmann::json::parse(read_text(root, "scenario_resolved"));
        H5::Group g = file.openGroup("/state");
        for_each_state_field(c.state, StateReader{g});
        H5::Group r = file.openGroup("/progress");
        StateReader{r}.scalar("observables", c.observables);
        c.progress.next_sample = read_scalar_attr<double>(r, "next_sample");
        c.progress.resumes = read_scalar_attr<std::int64_t>(r, "resumes");
        c.progress.resumed_from_step = read_scalar_attr<std::int64_t>(r, "resumed_from_step");
        H5::Group eg = r.openGroup("events");
        StateReader{eg}.scalar("tracker", c.progress.events.tracker());
        std::vector<std::uint8_t> ev_bytes;
        read_array(eg, "catalogue", ev_bytes);
        if (ev_bytes.size() % sizeof(SlipEvent) != 0)
            throw CheckpointError("event catalogue has a partial event");
        auto& ev = c.progress.events.mutable_events();
        ev.resize(ev_bytes.size() / sizeof(SlipEvent));
        if (!ev.empty()) std::memcpy(ev.data(), ev_bytes.data(), ev_bytes.size());
        H5::Group gg = r.openGroup("grains");
        read_array(gg, "turns", c.progress.grains.turns);
        StateReader{gg}.scalar("contact_motion", c.progress.grains.motion);
        c.progress.warnings =
            nlohmann::json::parse(read_text(r, "warnings")).get<std::vector<std::string>>();
        H5::Group sg = r.openGroup("series");
        const auto& cols = Series::columns();
        for (std::size_t k = 0; k < cols.size(); ++k)
            read_array(sg, cols[k], c.progress.series.data[k]);
        for (const auto& col : c.progress.series.data)
            if (col.size() != c.progress.series.size())
                throw CheckpointError("series columns differ in length");
        if (state_digest(c.state) != read_fixed_string_attr(root, "state_digest"))
            throw CheckpointError("State digest mismatch (damaged file)");
        if (progress_digest(c.progress, c.observables) !=
            read_fixed_string_attr(root, "progress_digest"))
            throw CheckpointError("progress digest mismatch (damaged file)");
        if (c.state.step != read_scalar_attr<std::int64_t>(root, "step"))
            throw CheckpointError("step attribute disagrees with the State");
    } catch (const H5DataError& e) {
        throw CheckpointError(e.what());
    } catch (const H5::Exception& e) {
        throw CheckpointError("HDF5: " + e.getDetailMsg());
    } catch (const nlohmann::json::exception& e) {
        throw CheckpointError(std::string("bad metadata: ") + e.what());
    } catch (const std::bad_alloc&) {
        // A size HDF5 read from the file asked for more memory than there is: a damaged file
        // whose checksum was rewritten (or one too large for this machine); either way not
        // usable, and an older checkpoint may be.
        throw CheckpointError(
            "out of memory while reading it (a damaged size, or a file too "
            "large for this machine)");
    } catch (const std::length_error&) {
        throw CheckpointError("a length in the file is beyond any array (damaged file)");
    }
    return c;
}

}  // namespace lsm::io
