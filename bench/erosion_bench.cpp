// Erosion's cost on top of the fluid (issue 25): the sand castle preset (assets/scenes/
// sand_castle.json: fluid 64 cells along its box, castle 128 cells), timed one World::step of
// 1/60 s per iteration after 30 warm-up steps, with erosion and deposition on (/1) or off (/0).
// Counters (medians over the timed steps, ms): fluid_ms (the fluid stage), erosion_ms (settling,
// the speeds, the surface motion, the exchange), step_ms (the whole step), and
// erosion_share_pct = erosion / fluid; the same as means and as the median over frames (see the
// counters' comment below). Arg(2): erosion on with the surfaces stepped every step
// (erosionInterval 1), the cost before sub-cycling. Target on 2 cores: erosion adds at most 20% to the fluid
// step; the castle live at most 33 ms per step. Run:
//   build/bench/corrode_bench --benchmark_filter=CastleErosion
#include <benchmark/benchmark.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "world.h"

namespace {

using namespace corrode;

double medianOf(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

void BM_CastleErosion(benchmark::State& state) {
    setThreadCount(2);
    SceneDef def;
    World world;
    if (std::string err = loadNamedScene("sand_castle", SceneLoadOptions{}, SceneBuildOptions{}, &def, &world);
        !err.empty()) {
        state.SkipWithError(err.c_str());
        return;
    }
    world.settings.erosion = world.settings.deposition = state.range(0) != 0;
    if (state.range(0) == 2) world.settings.erosionInterval = 1;
    for (int i = 0; i < 30; ++i) world.step(def.timeStep);
    std::vector<double> fluid, erosion, total;
    for (auto _ : state) {
        world.step(def.timeStep);
        const StepProfile& p = world.profile();
        fluid.push_back(p.fluid);
        erosion.push_back(p.erosion);
        total.push_back(p.total);
    }
    state.counters["fluid_ms"] = medianOf(fluid);
    state.counters["erosion_ms"] = medianOf(erosion);
    state.counters["step_ms"] = medianOf(total);
    state.counters["erosion_share_pct"] = 100.0 * medianOf(erosion) / std::max(medianOf(fluid), 1e-9);
    // The surfaces step every WorldSettings::erosionInterval steps (2): per step the erosion
    // stage alternates between settling alone and settling + the surface step, so the median
    // step above shows the full surface step; the means and the medians over frames (two steps,
    // the scene's 30 fps at 1/60 s) show its cost per step of simulated time.
    double fSum = 0.0, eSum = 0.0;
    std::vector<double> frameShare;
    for (size_t i = 0; i < fluid.size(); ++i) {
        fSum += fluid[i];
        eSum += erosion[i];
        if (i % 2 == 1) frameShare.push_back(100.0 * (erosion[i] + erosion[i - 1]) / std::max(fluid[i] + fluid[i - 1], 1e-9));
    }
    state.counters["erosion_mean_ms"] = eSum / std::max<size_t>(erosion.size(), 1);
    state.counters["fluid_mean_ms"] = fSum / std::max<size_t>(fluid.size(), 1);
    state.counters["erosion_share_mean_pct"] = 100.0 * eSum / std::max(fSum, 1e-9);
    state.counters["erosion_share_frame_median_pct"] = medianOf(frameShare);
    state.counters["eroded_kg"] = world.totals().erodedMass;
}

BENCHMARK(BM_CastleErosion)->Arg(1)->Arg(2)->Arg(0)->Iterations(30)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
