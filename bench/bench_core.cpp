// Micro-benchmarks of the core (Google Benchmark). Speed is measured here, never in tests.
//   build/bench/bench_core --benchmark_min_time=0.5 [--benchmark_filter=...]
// Items per second are particle-steps per second for the step benchmarks, bonds per second
// for the bond pass, pairs per second for the friction solve.
//
// BM_SceneRequires pairs a scene with one without a feature it does not need ("model only
// what a scene requires", issue 8): the difference in time is what the step saves by not
// modelling it.
#include <benchmark/benchmark.h>
#include <omp.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>

#include "lsm/contacts.hpp"
#include "lsm/forces.hpp"
#include "lsm/friction.hpp"
#include "lsm/stepper.hpp"

using namespace lsm;

namespace {

Params flat_fault(FrictionMethod method, int nx = 64, int rows = 32) {
    Params p;
    p.geometry.nx = nx;
    p.geometry.block_rows = rows;
    p.friction.method = method;
    p.time.dt = 0.1;
    return p;
}

// The flat fault's 4,096 particles with the fault welded: every lattice neighbour bonded, so
// no particle can ever touch unbonded (the elastic floor LAMMPS is timed on as well).
Scene welded(const Params& p) {
    LatticeSpec spec;
    spec.nx = p.geometry.nx;
    spec.nrows = 2 * p.geometry.block_rows;
    spec.fault_row = 0;  // no fault
    return build_lattice(p, spec);
}

// A flat fault loaded for 2000 time units (stick phase, all contacts static) as the start.
Simulation loaded(const Params& p, int steps = 20000) {
    Simulation sim(build_two_blocks(p));
    for (int k = 0; k < steps; ++k) sim.step();
    return sim;
}

void count_steps(benchmark::State& st, const Simulation& sim) {
    st.SetItemsProcessed(st.iterations() * sim.model().n);
    st.counters["contacts"] = static_cast<double>(sim.observables().contacts);
    st.counters["friction_solves"] = static_cast<double>(sim.state().friction.solves);
}

// ---- one full step ------------------------------------------------------------------------

void BM_FlatFaultStep(benchmark::State& st) {
    const auto method = static_cast<FrictionMethod>(st.range(0));
    omp_set_num_threads(static_cast<int>(st.range(1)));
    Simulation sim = loaded(flat_fault(method));
    for (auto _ : st) sim.step();
    count_steps(st, sim);
    st.SetLabel(to_string(method));
}
BENCHMARK(BM_FlatFaultStep)
    ->ArgsProduct({{static_cast<int>(FrictionMethod::none), static_cast<int>(FrictionMethod::lsm)},
                   {1, 2}})
    ->ArgNames({"method", "threads"})
    ->Unit(benchmark::kMicrosecond);

// The elastic lattice alone (bonds, viscosity, plates; no unbonded contacts), lsm friction
// configured: the step never enters the friction code.
void BM_ElasticLatticeStep(benchmark::State& st) {
    omp_set_num_threads(static_cast<int>(st.range(0)));
    Params p = flat_fault(FrictionMethod::lsm);
    p.material.r_break.block = kUnbreakable;  // as the LAMMPS floor: no break test
    Simulation sim(welded(p));
    for (int k = 0; k < 2000; ++k) sim.step();
    for (auto _ : st) sim.step();
    count_steps(st, sim);
}
BENCHMARK(BM_ElasticLatticeStep)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond);

// Cost per particle-step across sizes (issue 8: within 1.5x from 4,096 to 1,048,576).
void BM_StepBySize(benchmark::State& st) {
    omp_set_num_threads(static_cast<int>(st.range(1)));
    const int nx = static_cast<int>(st.range(0));
    Simulation sim(build_two_blocks(flat_fault(FrictionMethod::lsm, nx, nx / 2)));
    for (int k = 0; k < 50; ++k) sim.step();
    for (auto _ : st) sim.step();
    count_steps(st, sim);
}
BENCHMARK(BM_StepBySize)
    ->ArgsProduct({{64, 128, 256, 512, 1024}, {1}})
    ->ArgNames({"nx", "threads"})
    ->Unit(benchmark::kMicrosecond);

// ---- "model only what a scene requires" -------------------------------------------------

enum Variant : int { kFull = 0, kNoContacts = 1, kUnbreakable = 2, kInviscid = 3, kBare = 4 };
const char* variant_name(int v) {
    switch (v) {
        case kFull:
            return "fault, breakable, nu>0";
        case kNoContacts:
            return "welded: no unbonded contacts";
        case kUnbreakable:
            return "unbreakable bonds";
        case kInviscid:
            return "nu = 0";
        default:
            return "welded, unbreakable, nu = 0";
    }
}

void BM_SceneRequires(benchmark::State& st) {
    omp_set_num_threads(1);
    const int v = static_cast<int>(st.range(0));
    Params p = flat_fault(FrictionMethod::lsm);
    if (v == kUnbreakable || v == kBare) p.material.r_break.block = kUnbreakable;
    if (v == kInviscid || v == kBare) p.material.viscosity = 0.0;
    const bool weld = v == kNoContacts || v == kBare;
    // Loaded with the plates' normal force into the stick phase; the inviscid lattice rings,
    // but nothing breaks within the warm-up (r_break 1.1).
    Simulation sim(weld ? welded(p) : build_two_blocks(p));
    for (int k = 0; k < 20000; ++k) sim.step();
    for (auto _ : st) sim.step();
    count_steps(st, sim);
    st.SetLabel(variant_name(v));
}
BENCHMARK(BM_SceneRequires)->DenseRange(0, 4)->ArgName("variant")->Unit(benchmark::kMicrosecond);

// ---- pieces of the step -------------------------------------------------------------------

// The bond pass (Eqs. 5-7) over the flat fault's 12,032 bonds; arg: r_break finite or not.
void BM_BondForces(benchmark::State& st) {
    omp_set_num_threads(1);
    Params p = flat_fault(FrictionMethod::none);
    if (st.range(0) == 0) p.material.r_break.block = kUnbreakable;
    Simulation sim(build_two_blocks(p));
    for (int k = 0; k < 100; ++k) sim.step();  // strained: not every bond at r0
    Workspace ws = sim.workspace();
    for (auto _ : st)
        benchmark::DoNotOptimize(compute_elastic_forces(sim.model(), sim.state(), ws));
    st.SetItemsProcessed(st.iterations() * static_cast<std::int64_t>(sim.model().bonds.size()));
    st.SetLabel(st.range(0) ? "breakable" : "unbreakable");
}
BENCHMARK(BM_BondForces)->Arg(1)->Arg(0)->ArgName("breakable")->Unit(benchmark::kMicrosecond);

// Contact detection over the fault faces (128 face particles per face).
void BM_ContactUpdate(benchmark::State& st) {
    omp_set_num_threads(1);
    Simulation sim = loaded(flat_fault(FrictionMethod::none));
    Workspace ws = sim.workspace();
    for (auto _ : st) {
        ws.candidates_valid = st.range(0) != 0;  // 0: rebuild the Verlet list every time
        update_contacts(sim.model(), sim.state(), ws);
    }
    st.counters["contacts"] = static_cast<double>(ws.contacts.size());
    st.SetLabel(st.range(0) ? "reuse list" : "rebuild list");
}
BENCHMARK(BM_ContactUpdate)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// One lsm friction solve (a half step's QP) by fault length: thin blocks (4 rows) loaded until
// the faces touch along the whole fault, then the solve of the last half step repeated from
// the same friction memory.
void BM_FrictionSolve(benchmark::State& st) {
    omp_set_num_threads(1);
    const int nx = static_cast<int>(st.range(0));
    Simulation sim = loaded(flat_fault(FrictionMethod::lsm, nx, 4), 3000);
    const Workspace& ws = sim.workspace();
    const std::vector<double>& vx = sim.state().vx;
    const std::vector<double>& vz = sim.state().vz;
    HalfStep hs;
    hs.h = 0.05;
    hs.vx_start = vx.data();
    hs.vz_start = vz.data();
    hs.vx_free = vx.data();
    hs.vz_free = vz.data();
    hs.response = ws.response.data();
    auto solver = make_friction_solver(sim.model());
    FrictionCounters counters;
    FrictionOutput out;
    FrictionPairs memory;
    for (auto _ : st) {
        memory = sim.state().pairs;
        solver->solve(sim.model(), ws.contacts, hs, memory, counters, out);
    }
    st.SetItemsProcessed(st.iterations() * static_cast<std::int64_t>(ws.contacts.size()));
    st.counters["pairs"] = static_cast<double>(ws.contacts.size());
}
BENCHMARK(BM_FrictionSolve)
    ->Arg(64)
    ->Arg(256)
    ->Arg(1024)
    ->ArgName("nx")
    ->Unit(benchmark::kMicrosecond);

// ---- the gouge (scenarios/gouge.yaml scaled by nx: blocks 3/8 and gouge 1/4 of nx rows) ----

Params gouge(int nx) {
    Params p;
    p.geometry.nx = nx;
    p.geometry.block_rows = 3 * nx / 8;
    p.geometry.gouge.rows = nx / 4;
    p.material.mu = 0.42;
    p.material.r_break.grain = 1.5;
    p.material.r_break.between_grains = kUnbonded;
    p.material.r_break.gouge_block = kUnbonded;
    p.material.r_break.block = kUnbreakable;
    p.loading.sigma_n_mpa = 150.0;
    p.friction.method = FrictionMethod::lsm;
    p.time.policy = DtPolicy::adaptive;
    p.time.dt = 0.2;
    return p;
}

// A gouge of nx x nx particles stepped to model time 400 (the layer pressed together and
// sheared: ~5,700 touching pairs at nx = 128, most of them dynamic). Built once per size.
const Simulation& loaded_gouge(int nx) {
    static std::map<int, std::unique_ptr<Simulation>> built;
    auto& sim = built[nx];
    if (!sim) {
        const int threads = omp_get_max_threads();
        omp_set_num_threads(1);  // the same State whatever the benchmark's thread count
        sim = std::make_unique<Simulation>(build_two_blocks(gouge(nx)));
        while (sim->state().time < 400.0) sim->step();
        omp_set_num_threads(threads);
    }
    return *sim;
}

// One lsm friction solve of a real gouge half step: the State's velocities as the start, the
// frictionless end of the first (implicit) half kick from the Workspace's elastic forces and
// responses, the State's friction memory; the solve repeated from that memory. kept:1 repeats
// it on the same contacts, so each solve keeps the last one's factors (the second half kick
// at an instant); kept:0 alternates with the contacts' tangents moved by one ulp, so each
// solve factors anew (the first half kick, at new positions).
void BM_GougeFrictionSolve(benchmark::State& st) {
    omp_set_num_threads(static_cast<int>(st.range(1)));
    const Simulation& sim = loaded_gouge(static_cast<int>(st.range(0)));
    const Model& m = sim.model();
    const Workspace& ws = sim.workspace();
    const State& s = sim.state();
    HalfStep hs;
    hs.h = 0.5 * s.dt.next;
    std::vector<double> vfx(s.vx), vfz(s.vz);
    for (std::size_t p = 0; p < vfx.size(); ++p) {
        if (ws.response[p] == 0.0) continue;  // plates: prescribed
        vfx[p] = (s.vx[p] + hs.h * ws.fx[p] / m.mass) * ws.response[p];
        vfz[p] = (s.vz[p] + hs.h * ws.fz[p] / m.mass) * ws.response[p];
    }
    hs.vx_start = s.vx.data();
    hs.vz_start = s.vz.data();
    hs.vx_free = vfx.data();
    hs.vz_free = vfz.data();
    hs.response = ws.response.data();
    std::vector<Contact> moved = ws.contacts;
    for (Contact& c : moved) c.tx = std::nextafter(c.tx, 2.0);
    const bool kept = st.range(2) != 0;
    auto solver = make_friction_solver(m);
    FrictionCounters counters;
    FrictionOutput out;
    FrictionPairs memory;
    std::int64_t k = 0;
    for (auto _ : st) {
        memory = s.pairs;
        solver->solve(m, kept || (k++ & 1) == 0 ? ws.contacts : moved, hs, memory, counters, out);
    }
    st.SetItemsProcessed(st.iterations() * static_cast<std::int64_t>(ws.contacts.size()));
    st.counters["pairs"] = static_cast<double>(ws.contacts.size());
    st.counters["newton"] =
        static_cast<double>(counters.newton_iterations) / static_cast<double>(st.iterations());
    st.counters["unconverged"] = static_cast<double>(counters.unconverged);
    // Per solve: pairs ending static or stopping (the free set) and components factored.
    const auto per_solve = [&](std::int64_t v) {
        return static_cast<double>(v) / static_cast<double>(st.iterations());
    };
    st.counters["free"] = per_solve(counters.static_pairs);
    st.counters["largest"] = static_cast<double>(counters.largest_component);
    st.counters["components"] = per_solve(counters.component_factorizations_dense +
                                          counters.component_factorizations_sparse);
}
BENCHMARK(BM_GougeFrictionSolve)
    ->ArgsProduct({{32, 64, 128}, {1}, {0}})
    ->Args({128, 1, 1})
    ->Args({128, 2, 0})
    ->ArgNames({"nx", "threads", "kept"})
    ->Unit(benchmark::kMicrosecond);

// A whole gouge step (adaptive dt, lsm friction) from the loaded nx = 128 gouge.
void BM_GougeStep(benchmark::State& st) {
    omp_set_num_threads(static_cast<int>(st.range(0)));
    Simulation sim(build_two_blocks(gouge(128)));
    sim.set_state(loaded_gouge(128).state());  // every run starts from the same State
    for (auto _ : st) sim.step();
    count_steps(st, sim);
}
BENCHMARK(BM_GougeStep)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
