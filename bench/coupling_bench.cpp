// Two-way rigid-fluid coupling cost (issue 26: at most 2 ms per body per step at 64 x 32 x 64).
//
//   BM_Coupling/N/1   N boxes (10 cm, 600 kg/m^3) floating in a 1 x 0.5 x 1 m tank 25 cm deep,
//                     64 x 32 x 64 cells (h = 1/64 m), two-way (rigid fluid)
//   BM_Coupling/N/0   the same, one-way (FluidPart::twoWay false): the comparison
//
// One World::step of 1/60 s per iteration. Counters (per-step medians, ms): coupling_ms (the
// coupling's hooks inside stepFluid, RigidCouplingState::ms), coupling_ms_per_body, fluid_ms
// (the fluid stage) and step_ms (the whole World::step). Run:
//   build/bench/corrode_bench --benchmark_filter=Coupling
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdlib>
#include <vector>

#include "core/parallel.h"
#include "world.h"

namespace {

using namespace corrode;

double medianOf(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

void buildTank(int bodies, bool twoWay, World* w) {
    w->settings.rigid.ground = true;
    w->settings.rigid.groundHeight = 0.0f;
    w->settings.rigid.allowSleep = false;
    for (int n = 0; n < bodies; ++n) {
        BodyDef b;
        b.name = "box";
        b.shape = box(Vec3(0.05f));
        b.pose.translation = Vec3(0.2f + 0.2f * float(n % 4), 0.25f, 0.3f + 0.3f * float(n / 4));
        b.resolution = 24;
        b.density.base = 600.0f;
        b.material.arrheniusA = 0.0f;
        b.dynamic = true;
        w->addBody(b);
    }
    FluidConfig c;
    c.resolution = Vec3i(64, 32, 64);
    c.spacing = 1.0f / 64.0f;
    FluidSettings s;
    s.faces[3].kind = FluidBoundary::Kind::Open;
    s.surface.particles = false;
    std::vector<Sdf> water{translate(box(Vec3(0.5f, 0.125f, 0.5f)), Vec3(0.5f, 0.125f, 0.5f))};
    w->configureFluid(c, s, water, true);
    w->fluid().twoWay = twoWay;
}

void BM_Coupling(benchmark::State& state) {
    const int bodies = int(state.range(0));
    const bool twoWay = state.range(1) != 0;
    if (!std::getenv("CORRODE_BENCH_THREADS")) setThreadCount(2);
    World w;
    buildTank(bodies, twoWay, &w);
    for (int i = 0; i < 5; ++i) w.step(1.0f / 60.0f);  // the boxes settle into the water
    std::vector<double> coupling, fluid, step;
    for (auto _ : state) {
        w.step(1.0f / 60.0f);
        coupling.push_back(w.fluid().state.coupling.ms);
        fluid.push_back(w.profile().fluid);
        step.push_back(w.profile().total);
    }
    state.counters["coupling_ms"] = medianOf(coupling);
    state.counters["coupling_ms_per_body"] = medianOf(coupling) / bodies;
    state.counters["fluid_ms"] = medianOf(fluid);
    state.counters["step_ms"] = medianOf(step);
}
BENCHMARK(BM_Coupling)
    ->Args({1, 1})
    ->Args({1, 0})
    ->Args({4, 1})
    ->Args({4, 0})
    ->Iterations(30)
    ->Unit(benchmark::kMillisecond);

}  // namespace
