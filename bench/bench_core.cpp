// Micro-benchmarks of the core (Google Benchmark). Speed is measured here, never in tests.
//   build/bench/bench_core --benchmark_min_time=0.5 [--benchmark_filter=...]
// Items per second are particle-steps per second for the step benchmarks.
#include <benchmark/benchmark.h>
#include <omp.h>

#include "lsm/contacts.hpp"
#include "lsm/forces.hpp"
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

// A flat fault loaded for 2000 time units (stick phase, all contacts static) as the start.
Simulation loaded(FrictionMethod method, int nx = 64, int rows = 32) {
    Simulation sim(build_two_blocks(flat_fault(method, nx, rows)));
    for (int k = 0; k < 20000; ++k) sim.step();
    return sim;
}

void BM_FlatFaultStep(benchmark::State& st) {
    const auto method = static_cast<FrictionMethod>(st.range(0));
    omp_set_num_threads(static_cast<int>(st.range(1)));
    Simulation sim = loaded(method);
    for (auto _ : st) sim.step();
    st.SetItemsProcessed(st.iterations() * sim.model().n);
    st.SetLabel(to_string(method));
}
BENCHMARK(BM_FlatFaultStep)
    ->ArgsProduct({{static_cast<int>(FrictionMethod::none), static_cast<int>(FrictionMethod::lsm)},
                   {1, 2}})
    ->ArgNames({"method", "threads"})
    ->Unit(benchmark::kMicrosecond);

// Cost per particle-step across sizes (issue 8: within 1.5x from 4,096 to 1,048,576).
void BM_StepBySize(benchmark::State& st) {
    omp_set_num_threads(1);
    const int nx = static_cast<int>(st.range(0));
    Simulation sim(build_two_blocks(flat_fault(FrictionMethod::lsm, nx, nx / 2)));
    for (int k = 0; k < 50; ++k) sim.step();
    for (auto _ : st) sim.step();
    st.SetItemsProcessed(st.iterations() * sim.model().n);
}
BENCHMARK(BM_StepBySize)->Arg(64)->Arg(256)->Arg(1024)->Unit(benchmark::kMicrosecond);

void BM_ElasticForces(benchmark::State& st) {
    omp_set_num_threads(1);
    Scene sc = build_two_blocks(flat_fault(FrictionMethod::none));
    Workspace ws;
    ws.fx.assign(static_cast<std::size_t>(sc.model.n), 0.0);
    ws.fz.assign(static_cast<std::size_t>(sc.model.n), 0.0);
    for (auto _ : st) benchmark::DoNotOptimize(compute_elastic_forces(sc.model, sc.state, ws));
    st.SetItemsProcessed(st.iterations() * static_cast<std::int64_t>(sc.model.bonds.size()));
}
BENCHMARK(BM_ElasticForces)->Unit(benchmark::kMicrosecond);

void BM_ContactUpdate(benchmark::State& st) {
    Simulation sim = loaded(FrictionMethod::none);
    Workspace ws = sim.workspace();
    for (auto _ : st) {
        ws.candidates_valid = st.range(0) != 0;  // 0: rebuild the Verlet list every time
        update_contacts(sim.model(), sim.state(), ws);
    }
    st.SetLabel(st.range(0) ? "reuse list" : "rebuild list");
}
BENCHMARK(BM_ContactUpdate)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
