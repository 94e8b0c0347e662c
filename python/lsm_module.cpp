// The compiled part of the Python module lsm (docs/PYTHON.md): bindings of the loader
// (runner/scenario), the lattice builder and the stepper (src/lsm), the checkpoint reader
// (runner/checkpoint) and the run (runner/run). Nothing here computes physics or writes a file
// of its own; it converts between Python and those functions.
#include <omp.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstddef>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "checkpoint.hpp"
#include "files.hpp"
#include "grains.hpp"
#include "lsm/digest.hpp"
#include "lsm/lattice.hpp"
#include "lsm/stepper.hpp"
#include "memory.hpp"
#include "run.hpp"
#include "scenario.hpp"
#include "step_limit.hpp"
#include "sweep.hpp"

namespace py = pybind11;

namespace {

// The dictionaries below name every field of these structs; a new field must be added here.
static_assert(lsm::kStateLayoutVersion == 9, "State changed: update the Python bindings' fields");
static_assert(lsm::io::kCheckpointFormatVersion == 5, "checkpoint changed: update the bindings");

// lsm-runner's --threads range.
constexpr int kMaxThreads = 256;

// An instance made by Cls.__new__(Cls) without __init__ has no C++ object: pybind11 hands its
// methods raw storage (they crashed reading it). Every attribute lookup and repr() checks that
// the object was built first.
template <class T>
void require_initialised(py::handle self, const char* name) {
    auto* inst = reinterpret_cast<py::detail::instance*>(self.ptr());
    const py::detail::value_and_holder vh =
        inst->get_value_and_holder(py::detail::get_type_info(typeid(T)), false);
    if (!vh || !vh.holder_constructed())
        throw py::type_error(std::string("lsm.") + name +
                             " was never initialised (made by __new__ without __init__)");
}
template <class T, class Cls>
void guard_uninitialised(Cls& cls, const char* name) {
    const py::object object_getattribute =
        py::module_::import("builtins").attr("object").attr("__getattribute__");
    cls.def("__getattribute__", [name, object_getattribute](py::handle self, py::handle attr) {
        // (what builds the object, or names its class, is looked up before it is built)
        const std::string a = py::str(attr).cast<std::string>();
        if (a != "__init__" && a != "__class__") require_initialised<T>(self, name);
        return object_getattribute(self, attr);
    });
}

void check_threads(int threads) {
    if (threads < 1 || threads > kMaxThreads)
        throw std::invalid_argument("threads = " + std::to_string(threads) + ": expected 1 to " +
                                    std::to_string(kMaxThreads));
}

// ---------------------------------------------------------------------------------------------
// Exceptions: the C++ failures as the Python classes of lsm/errors.py, by lsm-runner's exit
// codes (runner/main.cpp, report_failure).
// ---------------------------------------------------------------------------------------------

py::object error_class(const char* name) {
    return py::module_::import("lsm.errors").attr(name);
}

void raise(const char* name, const char* what) {
    PyErr_SetString(error_class(name).ptr(), what);
}

void translate_exceptions(std::exception_ptr p) {
    try {
        if (p) std::rethrow_exception(p);
    } catch (const lsm::io::ScenarioError& e) {
        const py::object cls = error_class("ScenarioError");
        std::string text = e.what();  // the first error, then any further ones, a line each
        for (const std::string& more : e.further) text += "\n" + more;
        const py::object exc = cls(text, e.file, e.line, e.column, e.key_path, e.message);
        PyErr_SetObject(cls.ptr(), exc.ptr());
    } catch (const lsm::io::Interrupted& e) {
        raise("Interrupted", e.what());
    } catch (const lsm::io::CheckpointError& e) {
        raise("CheckpointError", e.what());
    } catch (const lsm::NumericalFailure& e) {
        raise("NumericalError", e.what());
    } catch (const lsm::io::OutputError& e) {
        raise("OutputError", e.what());
    } catch (const std::filesystem::filesystem_error& e) {
        raise("OutputError", e.what());
    } catch (const std::invalid_argument& e) {  // InvalidState, a friction method this build lacks
        raise("InputError", e.what());
    }
}

// ---------------------------------------------------------------------------------------------
// Python values -> scenario text: a dict becomes block-style YAML, which the loader then reads
// like any file (the same validation, the same messages, positions in that text).
// ---------------------------------------------------------------------------------------------

bool is_mapping(py::handle v) {
    return py::isinstance<py::dict>(v);
}
bool is_sequence(py::handle v) {
    return py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v);
}

std::string quoted(const std::string& s) {
    return nlohmann::json(s).dump();  // JSON's double-quoted escapes are YAML's too
}

std::string float_text(double d) {
    if (std::isnan(d)) return ".nan";
    if (std::isinf(d)) return d > 0 ? ".inf" : "-.inf";
    return py::repr(py::float_(d)).cast<std::string>();  // shortest text that reads back as d
}

std::string scalar_text(py::handle v, const std::string& path) {
    if (v.is_none()) return "null";
    if (PyBool_Check(v.ptr())) return v.ptr() == Py_True ? "true" : "false";
    if (PyLong_Check(v.ptr())) return py::str(v).cast<std::string>();
    if (PyFloat_Check(v.ptr())) return float_text(v.cast<double>());
    if (PyUnicode_Check(v.ptr())) return quoted(v.cast<std::string>());
    if (py::hasattr(v, "__index__")) {  // numpy integers
        // (an __index__ that raises, a numpy array's say, leaves an exception set: cleared, and
        // the value refused below unless it is a float)
        if (PyObject* i = PyNumber_Index(v.ptr()))
            return py::str(py::reinterpret_steal<py::object>(i)).cast<std::string>();
        PyErr_Clear();
    }
    if (py::hasattr(v, "__float__")) {
        const double d = PyFloat_AsDouble(v.ptr());
        if (!(d == -1.0 && PyErr_Occurred())) return float_text(d);
        PyErr_Clear();
    }
    throw py::type_error("scenario value " + (path.empty() ? std::string("(top level)") : path) +
                         ": a " +
                         py::str(py::type::handle_of(v).attr("__name__")).cast<std::string>() +
                         " is not a number, string, boolean, None, list or dict");
}

std::string key_text(py::handle k, const std::string& path) {
    if (!PyUnicode_Check(k.ptr()))
        throw py::type_error("scenario key under " +
                             (path.empty() ? std::string("the top level") : path) +
                             ": keys are strings, not " +
                             py::str(py::type::handle_of(k).attr("__name__")).cast<std::string>());
    const std::string s = k.cast<std::string>();
    bool plain = !s.empty() && (std::isalpha(static_cast<unsigned char>(s[0])) || s[0] == '_');
    for (char c : s) plain = plain && (std::isalnum(static_cast<unsigned char>(c)) || c == '_');
    return plain ? s : quoted(s);
}

std::string child_path(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
}

// Scenarios nest a few levels; a deeper (or self-containing) dict is refused before the
// recursion could exhaust the stack.
constexpr long kMaxDepth = 64;
void check_depth(const std::string& path) {
    const long depth =
        std::count(path.begin(), path.end(), '.') + std::count(path.begin(), path.end(), '[');
    if (depth >= kMaxDepth)
        throw py::value_error("scenario value " + path.substr(0, 60) + "...: nested deeper than " +
                              std::to_string(kMaxDepth) + " levels (or it contains itself)");
}

// One line: {a: 1, b: [2, 3]}.
std::string flow_text(py::handle v, const std::string& path) {
    check_depth(path);
    if (is_mapping(v)) {
        std::string out = "{";
        bool first = true;
        for (auto kv : py::reinterpret_borrow<py::dict>(v)) {
            const std::string key = key_text(kv.first, path);
            out += (first ? "" : ", ") + key + ": " +
                   flow_text(kv.second, child_path(path, kv.first.cast<std::string>()));
            first = false;
        }
        return out + "}";
    }
    if (is_sequence(v)) {
        std::string out = "[";
        std::size_t i = 0;
        for (auto item : py::reinterpret_borrow<py::sequence>(v)) {
            out += (i ? ", " : "") + flow_text(item, path + "[" + std::to_string(i) + "]");
            ++i;
        }
        return out + "]";
    }
    return scalar_text(v, path);
}

void block_text(py::handle map, int indent, const std::string& path, std::string& out);

// A sequence: scalars on one line, a list of maps as "- key: value" blocks.
void sequence_text(py::handle seq, int indent, const std::string& path, std::string& out) {
    const std::string pad(static_cast<std::size_t>(indent), ' ');
    std::size_t i = 0;
    for (auto item : py::reinterpret_borrow<py::sequence>(seq)) {
        const std::string at = path + "[" + std::to_string(i++) + "]";
        if (is_mapping(item) && py::len(item) > 0) {
            std::string inner;
            block_text(item, indent + 2, at, inner);
            out += pad;
            out += "- ";
            out += inner.substr(static_cast<std::size_t>(indent) + 2);
        } else {
            out += pad;
            out += "- ";
            out += flow_text(item, at);
            out += '\n';
        }
    }
}

void block_text(py::handle map, int indent, const std::string& path, std::string& out) {
    check_depth(path);
    const std::string pad(static_cast<std::size_t>(indent), ' ');
    for (auto kv : py::reinterpret_borrow<py::dict>(map)) {
        const std::string key = key_text(kv.first, path);  // (a TypeError unless a str)
        const std::string at = child_path(path, kv.first.cast<std::string>());
        out += pad + key + ":";
        py::handle v = kv.second;
        bool scalars_only = is_sequence(v);
        if (scalars_only)
            for (auto item : py::reinterpret_borrow<py::sequence>(v))
                scalars_only = scalars_only && !is_mapping(item) && !is_sequence(item);
        if (is_mapping(v) && py::len(v) > 0) {
            out += "\n";
            block_text(v, indent + 2, at, out);
        } else if (is_sequence(v) && !scalars_only) {
            out += "\n";
            sequence_text(v, indent + 2, at, out);
        } else {
            out += ' ';  // appends: GCC 12's -Wrestrict misfires on " " + std::string
            out += flow_text(v, at);
            out += '\n';
        }
    }
}

// Overrides as lsm-runner's --set texts: a dict {"time.duration": 500} (a str value is taken
// as typed, like the command line's text after '='; other values are written as YAML), or a
// list of "key.path=value" strings.
std::vector<std::string> override_texts(py::handle overrides) {
    std::vector<std::string> out;
    if (overrides.is_none()) return out;
    if (is_mapping(overrides)) {
        for (auto kv : py::reinterpret_borrow<py::dict>(overrides)) {
            if (!PyUnicode_Check(kv.first.ptr()))
                throw py::type_error("overrides: keys are key paths (str), e.g. 'time.duration'");
            const std::string key = kv.first.cast<std::string>();
            const std::string value = PyUnicode_Check(kv.second.ptr())
                                          ? kv.second.cast<std::string>()
                                          : flow_text(kv.second, key);
            out.push_back(key + "=" + value);
        }
        return out;
    }
    if (PyUnicode_Check(overrides.ptr()))
        throw py::type_error("overrides: a dict {key.path: value} or a list of 'key.path=value'");
    for (auto item : py::reinterpret_borrow<py::iterable>(overrides)) {
        if (!PyUnicode_Check(item.ptr()))
            throw py::type_error("overrides: a list holds 'key.path=value' strings");
        out.push_back(item.cast<std::string>());
    }
    return out;
}

// JSON (nlohmann) -> Python, through the json module (the summary's numbers as written).
py::object to_python(const nlohmann::json& j) {
    return py::module_::import("json").attr("loads")(lsm::io::dump_json(j));
}

// ---------------------------------------------------------------------------------------------
// Scenario
// ---------------------------------------------------------------------------------------------

struct Scenario {
    lsm::io::LoadedScenario loaded;
    std::vector<std::string> overrides;  // the --set texts it was loaded with
    bool from_file = true;               // loaded.source is a path (else a display name)

    static std::shared_ptr<Scenario> file(const std::string& path, std::vector<std::string> o) {
        auto s = std::make_shared<Scenario>();
        s->loaded = lsm::io::load_scenario_file(path, o);
        s->overrides = std::move(o);
        return s;
    }
    static std::shared_ptr<Scenario> text(const std::string& text, const std::string& name,
                                          std::vector<std::string> o) {
        auto s = std::make_shared<Scenario>();
        s->loaded = lsm::io::load_scenario_text(text, name, o);
        s->overrides = std::move(o);
        s->from_file = false;
        return s;
    }
    // The same scenario with more overrides (a sweep case, lsm.run's overrides).
    std::shared_ptr<Scenario> with(const std::vector<std::string>& more) const {
        std::vector<std::string> all = overrides;
        all.insert(all.end(), more.begin(), more.end());
        return from_file ? file(loaded.source, all) : text(loaded.text, loaded.source, all);
    }
};
using ScenarioPtr = std::shared_ptr<Scenario>;

// A path argument as the file system takes it: str, bytes (decoded as os.fsdecode does) or
// os.PathLike; a NUL inside is a ValueError, as Python's open() gives (the C side would cut
// the path there and use another file).
std::string path_text(py::handle p) {
    const py::module_ os = py::module_::import("os");
    const std::string s = py::str(os.attr("fsdecode")(os.attr("fspath")(p))).cast<std::string>();
    if (s.find('\0') != std::string::npos) throw py::value_error("embedded null byte in a path");
    return s;
}

ScenarioPtr load_scenario(py::handle path, py::handle overrides) {
    return Scenario::file(path_text(path), override_texts(overrides));
}

ScenarioPtr scenario_from_dict(py::handle d, py::handle overrides, const std::string& name) {
    if (!is_mapping(d)) throw py::type_error("scenario_from_dict: expected a dict");
    std::string text;
    block_text(d, 0, "", text);
    if (text.empty()) text = "{}\n";
    return Scenario::text(text, name, override_texts(overrides));
}

ScenarioPtr scenario_of(py::handle what, py::handle overrides) {
    if (py::isinstance<Scenario>(what)) {
        const auto sc = what.cast<ScenarioPtr>();
        const auto more = override_texts(overrides);
        return more.empty() ? sc : sc->with(more);
    }
    if (is_mapping(what)) return scenario_from_dict(what, overrides, "<dict>");
    return load_scenario(what, overrides);
}

// ---------------------------------------------------------------------------------------------
// Structs -> dicts
// ---------------------------------------------------------------------------------------------

py::dict observables_dict(const lsm::Observables& o) {
    py::dict d;
    d["time"] = o.time;
    d["dt"] = o.dt;
    d["E_ke"] = o.E_ke;
    d["E_p"] = o.E_p;
    d["energy_error"] = o.energy_error;
    d["mu_f"] = o.mu_f;
    d["plate_normal"] = o.plate_normal;
    d["plate_shear"] = o.plate_shear;
    d["top_z"] = o.top_z;
    d["bottom_z"] = o.bottom_z;
    d["vmax"] = o.vmax;
    d["contacts"] = o.contacts;
    d["loaded"] = o.loaded;
    return d;
}

py::dict ledger_dict(const lsm::Ledger& L) {
    py::dict d;
    d["E0"] = L.E0;
    d["E_f"] = L.E_f;
    d["E_v"] = L.E_v;
    d["E_h"] = L.E_h;
    d["E_h_neg"] = L.E_h_neg;
    d["E_th"] = L.E_th;
    d["W_H"] = L.W_H;
    d["W_top"] = L.W_top;
    d["W_bottom"] = L.W_bottom;
    d["W_ext"] = L.W_ext();
    d["max_abs_W"] = L.max_abs_W;
    d["max_abs_imbalance"] = L.max_abs_imbalance;
    d["max_energy_error"] = L.max_energy_error();
    d["mu_f_weight"] = L.mu_f_weight;
    d["mu_f_sum"] = L.mu_f_sum;
    d["mu_f_sq_sum"] = L.mu_f_sq_sum;
    d["mu_f_min"] = L.mu_f_min;
    d["mu_f_max"] = L.mu_f_max;
    d["bonds_broken"] = L.bonds_broken;
    d["fault_slip"] = L.fault_slip;
    return d;
}

py::dict friction_dict(const lsm::FrictionCounters& c) {
    py::dict d;
    d["solves"] = c.solves;
    d["pair_solves"] = c.pair_solves;
    d["newton_iterations"] = c.newton_iterations;
    d["newton_max"] = c.newton_max;
    d["state_iterations"] = c.state_iterations;
    d["iterations"] = c.iterations;
    d["oscillations"] = c.oscillations;
    d["primal_rescues"] = c.primal_rescues;
    d["pgs_rescues"] = c.pgs_rescues;
    d["unconverged"] = c.unconverged;
    d["factorizations"] = c.factorizations;
    d["klu_factorizations"] = c.klu_factorizations;
    d["factor_updates"] = c.factor_updates;
    d["largest_system"] = c.largest_system;
    d["static_pairs"] = c.static_pairs;
    d["sliding_pairs"] = c.sliding_pairs;
    d["bouncing_pairs"] = c.bouncing_pairs;
    d["cundall_dt_violations"] = c.cundall_dt_violations;
    d["max_slip_residual"] = c.max_slip_residual;
    d["max_kkt_residual"] = c.max_kkt_residual;
    d["component_factorizations_dense"] = c.component_factorizations_dense;
    d["component_factorizations_sparse"] = c.component_factorizations_sparse;
    d["components_reused"] = c.components_reused;
    d["largest_component"] = c.largest_component;
    d["component_sizes"] =
        std::vector<std::int64_t>(std::begin(c.component_sizes), std::end(c.component_sizes));
    return d;
}

py::dict dt_dict(const lsm::DtRecord& r) {
    py::dict d;
    d["next"] = r.next;
    d["gamma_memory"] = r.gamma_memory;
    d["vmax_prev"] = r.vmax_prev;
    d["min"] = r.min;
    d["max"] = r.max;
    d["max_precision_factor"] = r.max_precision_factor;
    d["redone"] = r.redone;
    d["histogram"] = std::vector<double>(std::begin(r.histogram), std::end(r.histogram));
    d["quiet_time"] = r.quiet_time;
    return d;
}

py::dict event_dict(const lsm::io::SlipEvent& e) {
    py::dict d;
    d["t_start"] = e.t_start;
    d["t_end"] = e.t_end;
    d["mu_peak"] = e.mu_peak;
    d["mu_trough"] = e.mu_trough;
    d["t_peak"] = e.t_peak;
    d["t_trough"] = e.t_trough;
    d["heat"] = e.heat;
    d["heat_theoretical"] = e.heat_theoretical;
    d["kinetic_max"] = e.kinetic_max;
    d["radiated"] = e.radiated;
    d["slip"] = e.slip;
    d["vmax"] = e.vmax;
    d["E_h_end"] = e.E_h_end;
    d["E_th_end"] = e.E_th_end;
    d["drop"] = e.drop();
    return d;
}

// ---------------------------------------------------------------------------------------------
// Arrays
// ---------------------------------------------------------------------------------------------

// A read-only array over memory `owner` keeps alive (no copy).
py::array view(const py::dtype& dt, std::vector<py::ssize_t> shape,
               std::vector<py::ssize_t> strides, const void* data, py::handle owner) {
    py::array a(dt, std::move(shape), std::move(strides), data, owner);
    a.attr("flags").attr("writeable") = false;
    return a;
}

template <class T>
py::array vector_view(const std::vector<T>& v, py::handle owner) {
    return view(py::dtype::of<T>(), {static_cast<py::ssize_t>(v.size())},
                {static_cast<py::ssize_t>(sizeof(T))}, v.data(), owner);
}

// A std::vector handed over to numpy (moved, not copied; freed with the array).
template <class T>
py::array owned(std::vector<T>&& v, const py::dtype& dt) {
    auto* held = new std::vector<T>(std::move(v));
    const py::capsule owner(held, [](void* q) { delete static_cast<std::vector<T>*>(q); });
    return py::array(dt, {static_cast<py::ssize_t>(held->size())},
                     {static_cast<py::ssize_t>(sizeof(T))}, held->data(), owner);
}
template <class T>
py::array owned(std::vector<T>&& v) {
    return owned(std::move(v), py::dtype::of<T>());
}

// Workspace::contacts as a structured dtype (fields as in workspace.hpp).
py::dtype contact_dtype() {
    using lsm::Contact;
    py::list names, formats, offsets;
    auto field = [&](const char* name, const char* format, std::size_t offset) {
        names.append(name);
        formats.append(format);
        offsets.append(offset);
    };
    field("i", "<i4", offsetof(Contact, i));
    field("j", "<i4", offsetof(Contact, j));
    field("r", "<f8", offsetof(Contact, r));
    field("ex", "<f8", offsetof(Contact, ex));
    field("ez", "<f8", offsetof(Contact, ez));
    field("tx", "<f8", offsetof(Contact, tx));
    field("tz", "<f8", offsetof(Contact, tz));
    field("a_dyn", "<f8", offsetof(Contact, a_dyn));
    return py::dtype(names, formats, offsets, static_cast<py::ssize_t>(sizeof(Contact)));
}
static_assert(sizeof(lsm::Contact) == 56, "Contact changed: update contact_dtype()");
static_assert(sizeof(lsm::Bond) == 12 && offsetof(lsm::Bond, j) == 4 &&
                  offsetof(lsm::Bond, break_class) == 8,
              "Bond changed: update the bond views");

// ---------------------------------------------------------------------------------------------
// Simulation
// ---------------------------------------------------------------------------------------------

using Clock = std::chrono::steady_clock;

class PySimulation {
  public:
    PySimulation(ScenarioPtr scenario, int threads)
        : scenario_(std::move(scenario)), threads_(threads) {
        // (pybind11 passes None as an empty pointer)
        if (!scenario_) throw py::type_error("Simulation(scenario): an lsm.Scenario, not None");
        check_threads(threads);
        const lsm::io::LoadedScenario& sc = scenario_->loaded;
        // A sweep's scenario is a family of runs: its base alone would run none of them.
        if (const auto& over = sc.resolved["sweep"]["over"]; over.is_array() && !over.empty())
            throw lsm::io::ScenarioError(
                sc.source, 0, 0, "sweep",
                "the scenario is a sweep: a Simulation steps one run; give the case's values "
                "as overrides (lsm.load_scenario(path, overrides={...})) after removing "
                "'sweep', or run a case with lsm.run(..., sweep_case=N)");
        py::gil_scoped_release nogil;
        // What lsm-runner checks before a fresh run steps (run.cpp): memory, the step limit.
        lsm::io::check_memory(sc);
        sim_ = std::make_unique<lsm::Simulation>(lsm::build_two_blocks(sc.params));
        const lsm::io::StepLimitCheck limit =
            lsm::io::check_step_limit(sc, sim_->model(), sim_->state());
        warnings_ = limit.warnings;
        warnings_.insert(warnings_.end(), sc.warnings.begin(), sc.warnings.end());
    }

    // A Simulation continuing from a checkpoint's State (the scenario it was written for).
    static std::unique_ptr<PySimulation> from_checkpoint(py::handle path, int threads);

    void step(std::int64_t n) {
        if (n < 0) throw py::value_error("step(n): n must be >= 0");
        if (n == 0) return;
        std::int64_t k = 0;
        advance([&] { return ++k >= n; });
    }

    // Steps to model time `until` (the run's stop rule); callback(sim) after the first step at
    // or past each multiple of `every` (every step without `every`); a false result other than
    // None (False, numpy's False, 0) stops.
    // Returns whether `until` was reached.
    bool run(py::object self, std::optional<double> until, std::optional<double> every,
             py::object callback) {
        const double end = until.value_or(scenario_->loaded.run.duration);
        if (std::isnan(end)) throw py::value_error("run(until): until is NaN");
        if (every && !(*every > 0.0 && std::isfinite(*every)))
            throw py::value_error("run(every): every must be a positive finite model time");
        const bool calls = !callback.is_none();
        const double slack = 1e-6 * scenario_->loaded.params.time.dt;  // outputs.hpp's slack
        double next = every ? (std::floor(time() / *every) + 1.0) * *every : 0.0;
        auto due = [&] { return calls && time() + slack >= next; };
        const lsm::State& s = sim_->state();
        while (lsm::io::steps_remain(s, end)) {
            advance([&] { return !lsm::io::steps_remain(s, end) || due(); });
            if (!due()) continue;
            if (every)
                while (next <= time() + slack) next += *every;
            const py::object r = callback(self);
            if (r.is_none()) continue;
            const int truth = PyObject_IsTrue(r.ptr());  // numpy's False too
            if (truth < 0) throw py::error_already_set();
            if (truth == 0) return false;
        }
        return true;
    }

    const lsm::Simulation& sim() const {
        if (busy_) throw std::runtime_error("the Simulation is stepping in another thread");
        return *sim_;
    }
    double time() const { return sim_->state().time; }
    const ScenarioPtr& scenario() const { return scenario_; }
    int threads() const { return threads_; }
    void set_threads(int t) {
        check_threads(t);
        threads_ = t;
    }
    const std::vector<std::string>& warnings() const { return warnings_; }

    // The contacts as of the last step, copied once per step (their number changes from step
    // to step, so a view would not outlive the next one).
    py::object contacts() {
        const lsm::Simulation& s = sim();
        if (contacts_step_ != s.state().step || contacts_.is_none()) {
            const auto& c = s.workspace().contacts;
            py::array a(contact_dtype(),
                        std::vector<py::ssize_t>{static_cast<py::ssize_t>(c.size())},
                        std::vector<py::ssize_t>{static_cast<py::ssize_t>(sizeof(lsm::Contact))});
            if (!c.empty())
                std::memcpy(a.mutable_data(), c.data(), c.size() * sizeof(lsm::Contact));
            a.attr("flags").attr("writeable") = false;
            contacts_ = a;
            contacts_step_ = s.state().step;
        }
        return contacts_;
    }

  private:
    PySimulation(ScenarioPtr scenario, int threads, std::unique_ptr<lsm::Simulation> sim)
        : scenario_(std::move(scenario)), threads_(threads), sim_(std::move(sim)) {}

    struct Busy {
        explicit Busy(std::atomic<bool>& b) : b_(b) {
            if (b_.exchange(true))
                throw std::runtime_error("the Simulation is stepping in another thread");
        }
        ~Busy() { b_ = false; }
        Busy(const Busy&) = delete;
        Busy& operator=(const Busy&) = delete;
        std::atomic<bool>& b_;
    };

    // Steps until `stop()` after a step says so, without the GIL; every 0.1 s of wall time the
    // GIL is taken back for a moment so that Ctrl-C (KeyboardInterrupt) gets through.
    template <class Stop>
    void advance(Stop&& stop) {
        const Busy busy(busy_);
        // A failed step leaves the State as it stopped, halfway (its time advanced, its step
        // count not): there to inspect, not to step on.
        if (!failed_.empty())
            throw lsm::NumericalFailure(
                "this Simulation stopped at a numerical failure and takes no more steps (its "
                "State is the failed step's, for inspection; build a new one to run again): " +
                failed_);
        for (bool done = false; !done;) {
            {
                py::gil_scoped_release nogil;
                omp_set_num_threads(threads_);  // the calling thread's team, as lsm-runner's
                const auto t0 = Clock::now();
                do {
                    one_step();
                    done = stop();
                } while (!done && Clock::now() - t0 < std::chrono::milliseconds(100));
            }
            if (PyErr_CheckSignals() != 0) throw py::error_already_set();
        }
    }

    // run.cpp's step_or_diagnose: a blow-up names the step-limit warnings too.
    void one_step() {
        try {
            sim_->step();
        } catch (const lsm::NumericalFailure& e) {
            failed_ = lsm::io::with_step_limit_warnings(e.what(), warnings_);
            throw lsm::NumericalFailure(failed_);
        }
    }

    ScenarioPtr scenario_;
    int threads_ = 1;
    std::unique_ptr<lsm::Simulation> sim_;
    std::vector<std::string> warnings_;
    std::atomic<bool> busy_{false};
    std::string failed_;  // the numerical failure that stopped it ("" while it steps)
    std::int64_t contacts_step_ = -1;
    py::object contacts_ = py::none();
};

// The scenario a checkpoint was written for, through the loader (validated like a file).
ScenarioPtr checkpoint_scenario(const lsm::io::CheckpointData& c, const std::string& path) {
    auto s = Scenario::text(c.resolved.dump(2) + "\n", path + " (scenario)", {});
    if (s->loaded.sha256 != c.scenario_sha256)
        throw lsm::io::CheckpointError(path +
                                       ": the scenario in the checkpoint does not hash to "
                                       "its recorded sha256");
    return s;
}

std::unique_ptr<PySimulation> PySimulation::from_checkpoint(py::handle path_like, int threads) {
    check_threads(threads);
    const std::string path = path_text(path_like);
    lsm::io::CheckpointData c;
    {
        py::gil_scoped_release nogil;
        c = lsm::io::read_checkpoint(path);
    }
    ScenarioPtr sc = checkpoint_scenario(c, path);
    py::gil_scoped_release nogil;
    auto sim = std::make_unique<lsm::Simulation>(lsm::build_two_blocks(sc->loaded.params));
    sim->set_state(std::move(c.state));
    sim->restore_observables(c.observables);
    std::unique_ptr<PySimulation> out(new PySimulation(sc, threads, std::move(sim)));
    out->warnings_ = c.progress.warnings;
    return out;
}

// ---------------------------------------------------------------------------------------------
// Checkpoints and runs
// ---------------------------------------------------------------------------------------------

py::dict open_checkpoint(py::handle path_like) {
    const std::string path = path_text(path_like);
    lsm::io::CheckpointData c;
    {
        py::gil_scoped_release nogil;
        c = lsm::io::read_checkpoint(path);  // the checksum first, then format, versions, digests
    }
    py::dict out;
    out["path"] = path;
    out["state_digest"] = lsm::state_digest(c.state);
    out["scenario"] = checkpoint_scenario(c, path);
    out["scenario_sha256"] = c.scenario_sha256;
    out["code_version"] = c.code_version;
    out["observables"] = observables_dict(c.observables);

    lsm::State& s = c.state;
    py::dict st;
    st["step"] = s.step;
    st["time"] = s.time;
    st["x"] = owned(std::move(s.x));
    st["z"] = owned(std::move(s.z));
    st["vx"] = owned(std::move(s.vx));
    st["vz"] = owned(std::move(s.vz));
    st["bond_broken"] = owned(std::move(s.bond_broken), py::dtype("bool"));
    st["heat"] = owned(std::move(s.heat));
    py::dict pairs;
    pairs["key"] = owned(std::move(s.pairs.key));
    pairs["state"] = owned(std::move(s.pairs.state));
    pairs["accel"] = owned(std::move(s.pairs.accel));
    pairs["shear"] = owned(std::move(s.pairs.shear));
    st["pairs"] = pairs;
    st["friction"] = friction_dict(s.friction);
    st["dt"] = dt_dict(s.dt);
    st["ledger"] = ledger_dict(s.ledger);
    st["top_plate_shift"] = s.top_plate_shift;
    out["state"] = st;

    lsm::io::RunProgress& p = c.progress;
    py::dict pr;
    py::dict series;
    const auto& cols = lsm::io::Series::columns();
    for (std::size_t k = 0; k < cols.size(); ++k)
        series[cols[k].c_str()] = owned(std::move(p.series.data[k]));
    pr["series"] = series;
    pr["next_sample"] = p.next_sample;
    py::list events;
    for (const auto& e : p.events.events()) events.append(event_dict(e));
    pr["events"] = events;
    pr["resumes"] = p.resumes;
    pr["resumed_from_step"] = p.resumed_from_step;
    pr["warnings"] = p.warnings;
    py::dict grains;  // the grains' checkpointed memory (runner/grains.hpp)
    grains["turns"] = p.grains.turns;
    const lsm::io::ContactMotion& cm = p.grains.motion;
    grains["motion"] =
        py::dict(py::arg("slip") = cm.slip, py::arg("centre") = cm.centre,
                 py::arg("slip_heat") = cm.slip_heat, py::arg("centre_heat") = cm.centre_heat,
                 py::arg("rotation_heat") = cm.rotation_heat,
                 py::arg("deformation_heat") = cm.deformation_heat);
    pr["grains"] = grains;
    out["progress"] = pr;
    return out;
}

extern "C" void on_stop_signal(int sig) {
    lsm::io::g_stop_signal = sig;
}

// lsm-runner's signal rule for the length of one run: SIGINT/SIGTERM stop it at the next step
// boundary with a checkpoint (lsm.Interrupted); Python's handlers are put back afterwards. Only
// in the main thread, where Python handles signals.
class StopSignals {
  public:
    explicit StopSignals(bool install) : installed_(install) {
        if (!installed_) return;
        lsm::io::g_stop_signal = 0;
        struct sigaction sa {};
        sa.sa_handler = on_stop_signal;
        sigemptyset(&sa.sa_mask);
        sa.sa_flags = SA_RESTART;
        sigaction(SIGINT, &sa, &old_int_);
        sigaction(SIGTERM, &sa, &old_term_);
    }
    ~StopSignals() {
        if (!installed_) return;
        sigaction(SIGINT, &old_int_, nullptr);
        sigaction(SIGTERM, &old_term_, nullptr);
        lsm::io::g_stop_signal = 0;
    }
    StopSignals(const StopSignals&) = delete;
    StopSignals& operator=(const StopSignals&) = delete;

  private:
    bool installed_;
    struct sigaction old_int_ {};
    struct sigaction old_term_ {};
};

bool in_main_thread() {
    const py::module_ threading = py::module_::import("threading");
    return threading.attr("current_thread")().is(threading.attr("main_thread")());
}

// runner/main.cpp's dispatch for one run: the default directory runs/<name>, a sweep's case
// (sweep_case, like --sweep-case) in DIR/case_NNN with its description in the summary.
py::object run(py::handle what, py::handle out, bool resume, int threads, py::handle overrides,
               bool quiet, std::optional<int> sweep_case, bool tune_threads) {
    check_threads(threads);
    ScenarioPtr sc = scenario_of(what, overrides);
    const std::string base = !out.is_none()
                                 ? path_text(out)
                                 : (std::filesystem::path("runs") / sc->loaded.run.name).string();
    const auto cases = lsm::io::expand_sweep(sc->loaded, sc->overrides);
    lsm::io::RunOptions opt;
    opt.out_dir = base;
    opt.threads = threads;
    opt.quiet = quiet;
    opt.resume = resume;
    opt.tune_threads = tune_threads;
    if (sweep_case) {
        if (*sweep_case < 0 || static_cast<std::size_t>(*sweep_case) >= cases.size())
            throw lsm::io::ScenarioError(sc->loaded.source, 0, 0, "sweep",
                                         "sweep_case " + std::to_string(*sweep_case) +
                                             ": the scenario's sweep has " +
                                             std::to_string(cases.size()) + " cases");
        const auto& q = cases[static_cast<std::size_t>(*sweep_case)];
        sc = sc->with(q.overrides);
        opt.out_dir = (std::filesystem::path(base) / q.name).string();
        opt.sweep_case = {{"index", *sweep_case}, {"name", q.name}, {"values", q.values}};
    } else if (!cases.empty()) {
        throw lsm::io::ScenarioError(
            sc->loaded.source, 0, 0, "sweep",
            "the scenario's sweep has " + std::to_string(cases.size()) +
                " cases: lsm.run runs one of them (sweep_case=N, in DIR/case_NNN as "
                "lsm-runner --sweep-case N does); lsm-runner runs them all");
    }
    const StopSignals signals(in_main_thread());
    nlohmann::json summary;
    {
        py::gil_scoped_release nogil;
        summary = lsm::io::run_scenario(sc->loaded, opt);
    }
    return to_python(summary);
}

}  // namespace

PYBIND11_MODULE(_lsm, m) {
    m.doc() = "The compiled part of lsm (see the package's documentation, docs/PYTHON.md)";
    py::register_exception_translator(translate_exceptions);
    m.attr("__version__") = LSM_VERSION;
    m.attr("KIND_FREE") = static_cast<int>(lsm::ParticleKind::free);
    m.attr("KIND_TOP_PLATE") = static_cast<int>(lsm::ParticleKind::top_plate);
    m.attr("KIND_BOTTOM_PLATE") = static_cast<int>(lsm::ParticleKind::bottom_plate);
    m.attr("REGION_LOWER_BLOCK") = static_cast<int>(lsm::Region::lower_block);
    m.attr("REGION_GOUGE") = static_cast<int>(lsm::Region::gouge);
    m.attr("REGION_UPPER_BLOCK") = static_cast<int>(lsm::Region::upper_block);
    m.attr("SERIES_COLUMNS") = lsm::io::Series::columns();

    py::class_<Scenario, ScenarioPtr> scenario_class(
        m, "Scenario", "A validated scenario (lsm.load_scenario, lsm.scenario_from_dict)");
    scenario_class
        .def_property_readonly("name", [](const Scenario& s) { return s.loaded.run.name; })
        .def_property_readonly(
            "source", [](const Scenario& s) { return s.loaded.source; },
            "The file's path, or the display name of a dict's scenario")
        .def_property_readonly(
            "text", [](const Scenario& s) { return s.loaded.text; },
            "The YAML text the loader read (a dict's, as written for it)")
        .def_property_readonly(
            "overrides", [](const Scenario& s) { return s.overrides; },
            "The --set texts it was loaded with")
        .def_property_readonly(
            "sha256", [](const Scenario& s) { return s.loaded.sha256; },
            "SHA-256 of the resolved document (summary.json's scenario.sha256)")
        .def_property_readonly(
            "resolved", [](const Scenario& s) { return to_python(s.loaded.resolved); },
            "The resolved document: every field, defaults filled in (a new dict)")
        .def_property_readonly("warnings", [](const Scenario& s) { return s.loaded.warnings; })
        .def("__repr__", [](py::handle self) {
            require_initialised<Scenario>(self, "Scenario");  // (repr() does not look it up)
            const Scenario& s = self.cast<const Scenario&>();
            return "<lsm.Scenario '" + s.loaded.run.name + "' from " + s.loaded.source + ">";
        });
    guard_uninitialised<Scenario>(scenario_class, "Scenario");

    m.def("load_scenario", &load_scenario, py::arg("path"), py::arg("overrides") = py::none(),
          "A scenario file, validated like lsm-runner's (overrides: {key.path: value} or "
          "['key.path=value', ...], as --set); lsm.ScenarioError names file:line:column and key");
    m.def("scenario_from_dict", &scenario_from_dict, py::arg("d"),
          py::arg("overrides") = py::none(), py::arg("name") = "<dict>",
          "A scenario from a dict laid out like the YAML file, written as YAML and validated "
          "like a file (positions are in Scenario.text; `name` is its display name)");

    py::class_<PySimulation> simulation_class(
        m, "Simulation", "The lattice of a scenario and its stepper (lsm-runner's own)");
    simulation_class.def(py::init<ScenarioPtr, int>(), py::arg("scenario"), py::arg("threads") = 1)
        .def_static("from_checkpoint", &PySimulation::from_checkpoint, py::arg("path"),
                    py::arg("threads") = 1,
                    "Continue from a checkpoint's State (checksum and digests verified first)")
        .def("step", &PySimulation::step, py::arg("n") = 1, "Take n steps (the GIL released)")
        .def(
            "run",
            [](py::object self, std::optional<double> until, std::optional<double> every,
               py::object callback) {
                return self.cast<PySimulation&>().run(self, until, every, std::move(callback));
            },
            py::arg("until") = py::none(), py::arg("every") = py::none(),
            py::arg("callback") = py::none(),
            "Step to model time `until` (default: time.duration) by lsm-runner's stop rule; "
            "callback(sim) after the first step at or past each multiple of `every` (every "
            "step "
            "if None); a callback returning False (any false value but None) stops. Returns "
            "whether `until` was reached")
        .def(
            "state_digest",
            [](const PySimulation& s) { return lsm::state_digest(s.sim().state()); },
            "SHA-256 of the State (summary.json's state_digest after the same steps)")
        .def_property_readonly("scenario", &PySimulation::scenario)
        .def_property("threads", &PySimulation::threads, &PySimulation::set_threads)
        .def_property_readonly("warnings", &PySimulation::warnings,
                               "The step limit's and the loader's warnings (as a run's summary)")
        .def_property_readonly("time", [](const PySimulation& s) { return s.sim().state().time; })
        .def_property_readonly("steps", [](const PySimulation& s) { return s.sim().state().step; })
        .def_property_readonly(
            "dt", [](const PySimulation& s) { return s.sim().state().dt.next; },
            "The step the next step takes")
        .def_property_readonly("n", [](const PySimulation& s) { return s.sim().model().n; })
        .def_property_readonly("nx", [](const PySimulation& s) { return s.sim().model().nx; })
        .def_property_readonly("nrows", [](const PySimulation& s) { return s.sim().model().nrows; })
        .def_property_readonly("length_x",
                               [](const PySimulation& s) { return s.sim().model().length_x; })
        .def_property_readonly("periodic_x",
                               [](const PySimulation& s) { return s.sim().model().periodic_x; })
        .def_property_readonly("normal_force",
                               [](const PySimulation& s) { return s.sim().model().normal_force; })
        .def_property_readonly("plate_speed",
                               [](const PySimulation& s) { return s.sim().model().plate_speed; })
        .def_property_readonly(
            "observables",
            [](const PySimulation& s) { return observables_dict(s.sim().observables()); })
        .def_property_readonly(
            "ledger", [](const PySimulation& s) { return ledger_dict(s.sim().state().ledger); })
        .def_property_readonly(
            "friction_counters",
            [](const PySimulation& s) { return friction_dict(s.sim().state().friction); })
        // State arrays: views of the State's own buffers (their sizes never change in a run).
        .def_property_readonly("x",
                               [](py::object self) {
                                   return vector_view(self.cast<PySimulation&>().sim().state().x,
                                                      self);
                               })
        .def_property_readonly("z",
                               [](py::object self) {
                                   return vector_view(self.cast<PySimulation&>().sim().state().z,
                                                      self);
                               })
        .def_property_readonly("vx",
                               [](py::object self) {
                                   return vector_view(self.cast<PySimulation&>().sim().state().vx,
                                                      self);
                               })
        .def_property_readonly("vz",
                               [](py::object self) {
                                   return vector_view(self.cast<PySimulation&>().sim().state().vz,
                                                      self);
                               })
        .def_property_readonly("heat",
                               [](py::object self) {
                                   return vector_view(self.cast<PySimulation&>().sim().state().heat,
                                                      self);
                               })
        .def_property_readonly(
            "broken",
            [](py::object self) {
                const auto& b = self.cast<PySimulation&>().sim().state().bond_broken;
                return view(py::dtype("bool"), {static_cast<py::ssize_t>(b.size())}, {1}, b.data(),
                            self);
            })
        // Model arrays: fixed for the life of the Simulation.
        .def_property_readonly("kind",
                               [](py::object self) {
                                   const auto& k = self.cast<PySimulation&>().sim().model().kind;
                                   return view(py::dtype::of<std::uint8_t>(),
                                               {static_cast<py::ssize_t>(k.size())}, {1}, k.data(),
                                               self);
                               })
        .def_property_readonly("region",
                               [](py::object self) {
                                   const auto& r = self.cast<PySimulation&>().sim().model().region;
                                   return view(py::dtype::of<std::uint8_t>(),
                                               {static_cast<py::ssize_t>(r.size())}, {1}, r.data(),
                                               self);
                               })
        .def_property_readonly("grain",
                               [](py::object self) {
                                   return vector_view(
                                       self.cast<PySimulation&>().sim().model().grain, self);
                               })
        .def_property_readonly("bonds",
                               [](py::object self) {
                                   const auto& b = self.cast<PySimulation&>().sim().model().bonds;
                                   return view(py::dtype::of<std::int32_t>(),
                                               {static_cast<py::ssize_t>(b.size()), 2},
                                               {static_cast<py::ssize_t>(sizeof(lsm::Bond)), 4},
                                               b.empty() ? nullptr : &b[0].i, self);
                               })
        .def_property_readonly("bond_class",
                               [](py::object self) {
                                   const auto& b = self.cast<PySimulation&>().sim().model().bonds;
                                   return view(py::dtype::of<std::uint8_t>(),
                                               {static_cast<py::ssize_t>(b.size())},
                                               {static_cast<py::ssize_t>(sizeof(lsm::Bond))},
                                               b.empty() ? nullptr : &b[0].break_class, self);
                               })
        .def_property_readonly("top_plate",
                               [](py::object self) {
                                   return vector_view(
                                       self.cast<PySimulation&>().sim().model().top_plate, self);
                               })
        .def_property_readonly("bottom_plate",
                               [](py::object self) {
                                   return vector_view(
                                       self.cast<PySimulation&>().sim().model().bottom_plate, self);
                               })
        .def_property_readonly("upper_face",
                               [](py::object self) {
                                   return vector_view(
                                       self.cast<PySimulation&>().sim().model().upper_face, self);
                               })
        .def_property_readonly("lower_face",
                               [](py::object self) {
                                   return vector_view(
                                       self.cast<PySimulation&>().sim().model().lower_face, self);
                               })
        .def_property_readonly("contacts", &PySimulation::contacts,
                               "Touching unbonded pairs at the current positions (found by the "
                               "last step; empty before the first), a structured array")
        .def("__repr__", [](py::handle self) {
            require_initialised<PySimulation>(self,
                                              "Simulation");  // (repr() does not look it up)
            const PySimulation& s = self.cast<const PySimulation&>();
            const auto& st = s.sim().state();
            return "<lsm.Simulation '" + s.scenario()->loaded.run.name +
                   "': " + std::to_string(s.sim().model().n) + " particles, step " +
                   std::to_string(st.step) + ", t = " + std::to_string(st.time) + ">";
        });
    guard_uninitialised<PySimulation>(simulation_class, "Simulation");

    m.def("open_checkpoint", &open_checkpoint, py::arg("path"),
          "A checkpoint's State, scenario and progress (checksum, versions and digests verified "
          "first, as lsm-runner --resume does)");
    m.def("run", &run, py::arg("scenario"), py::arg("out") = py::none(), py::arg("resume") = false,
          py::arg("threads") = 1, py::arg("overrides") = py::none(), py::arg("quiet") = true,
          py::arg("sweep_case") = py::none(), py::arg("tune_threads") = true,
          "lsm-runner's run: writes what it writes into `out` (default runs/<name>) and returns "
          "the summary as a dict; with threads > 1 it times steps on the threads and on one "
          "and keeps the faster unless tune_threads is False (--no-thread-tuning)");
}
