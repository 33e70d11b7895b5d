// The wall preset as it plays (issue 23): assets/scenes/wall.json with its own scripted shots
// (the strong line that cuts the top corner loose, then the stream through the middle), its
// solid resolution overridden, one World::step of 1/60 s per iteration over the preset's first
// 10 s (600 iterations). Frame spikes are the point, so the counters are the median and the p99
// of the step time and the per-stage medians and maxima (ms):
//   step_ms, step_p99_ms, step_max_ms       the whole World::step
//   chemistry_ms, advect_ms, reinit_ms, remesh_ms, other_ms   per-stage medians
//   advect_max_ms                          the largest advection time of a step
//   cpu_ms, cpu_p99_ms, cpu_max_ms         the process CPU time of a step (all threads): the
//                                          figure to compare builds by on a loaded machine
// Second argument: 1 = ChemistrySettings::normalShift (the default: a step that would need CFL
// sub-steps moves the surface by phi += F dt), 0 = always the WENO scheme with CFL sub-steps
// (what the engine did before issue 23; the preset's shots give the same results otherwise).
// Targets (2 cores, issue 23): p99 <= 8 ms at 96 and 128 cells, <= 16 ms at 256 (median <= 8).
// Run:
//   build/bench/corrode_bench --benchmark_filter=WallShots
#include <benchmark/benchmark.h>

#include <time.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "world.h"

namespace {

using namespace corrode;

constexpr float kDt = 1.0f / 60.0f;  // s
constexpr int kSteps = 600;          // the preset's first 10 s

// CPU seconds of the whole process (all threads): on a loaded machine the wall-clock time of a
// step mostly measures the other processes; this measures the step's own work (plus the pool's
// spin-waiting), comparable between builds run under different loads.
double processCpuMs() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

double quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t i = std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5));
    return v[i];
}

void BM_WallShots(benchmark::State& state) {
    const int res = int(state.range(0));
    setThreadCount(2);
    SceneDef def;
    SceneLoadOptions opts;
    opts.overrides.push_back("solids[0].resolution=" + std::to_string(res));
    World world;
    if (std::string err = loadNamedScene("wall", opts, SceneBuildOptions{}, &def, &world); !err.empty()) {
        state.SkipWithError(err.c_str());
        return;
    }
    world.settings.chemistry.normalShift = state.range(1) != 0;
    std::vector<double> total, chem, advect, reinit, mesh, other, cpu;
    for (auto _ : state) {
        const double c0 = processCpuMs();
        world.step(kDt);
        cpu.push_back(processCpuMs() - c0);
        const StepProfile& p = world.profile();
        total.push_back(p.total);
        chem.push_back(p.chemistry);
        advect.push_back(p.advect);
        reinit.push_back(p.reinit);
        mesh.push_back(p.mesh);
        other.push_back(p.total - p.chemistry - p.advect - p.reinit - p.mesh);
    }
    state.counters["step_ms"] = quantile(total, 0.5);
    state.counters["step_p99_ms"] = quantile(total, 0.99);
    state.counters["step_max_ms"] = quantile(total, 1.0);
    state.counters["chemistry_ms"] = quantile(chem, 0.5);
    state.counters["advect_ms"] = quantile(advect, 0.5);
    state.counters["advect_max_ms"] = quantile(advect, 1.0);
    state.counters["reinit_ms"] = quantile(reinit, 0.5);
    state.counters["reinit_max_ms"] = quantile(reinit, 1.0);
    state.counters["chemistry_max_ms"] = quantile(chem, 1.0);
    state.counters["remesh_ms"] = quantile(mesh, 0.5);
    state.counters["other_ms"] = quantile(other, 0.5);
    state.counters["cpu_ms"] = quantile(cpu, 0.5);
    state.counters["cpu_p99_ms"] = quantile(cpu, 0.99);
    state.counters["cpu_max_ms"] = quantile(cpu, 1.0);
    state.counters["bodies"] = double(world.bodies().size());
}

BENCHMARK(BM_WallShots)
    ->ArgNames({"res", "shift"})
    ->Args({96, 1})->Args({96, 0})->Args({128, 1})->Args({128, 0})->Args({256, 1})->Args({256, 0})
    ->Args({512, 1})
    ->Iterations(kSteps)
    ->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
