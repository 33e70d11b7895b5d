// Erosion's cost on top of the fluid (issue 25): the sand castle preset (assets/scenes/
// sand_castle.json: fluid 64 cells along its box, castle 128 cells), timed one World::step of
// 1/60 s per iteration after 30 warm-up steps, with erosion and deposition on (/1) or off (/0).
// Counters (medians over the timed steps, ms): fluid_ms (the fluid stage), erosion_ms (settling,
// the speeds, the surface motion, the exchange), step_ms (the whole step), and
// erosion_share_pct = erosion / fluid; the same as means and as the median over frames (see the
// counters' comment below). Arg(2): erosion on with the speeds sampled and the surfaces moved
// every step (erosionInterval and erosionMoveInterval 1), the cost before sub-cycling. Target on
// 2 cores: erosion adds at most 20% to the fluid step; the castle live at most 33 ms per step. Note erosion_share_* is erosion / fluid, not the
// issue's measure (the step with erosion on / off - 1, which also counts the remesh, the
// measures and the fluid's extra cost): BM_CastleErosionOverhead below gives that, same run. Run:
//   build/bench/corrode_bench --benchmark_filter=CastleErosion
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "erosion/surface_speed.h"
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
    if (state.range(0) == 2) world.settings.erosionInterval = world.settings.erosionMoveInterval = 1;
    if (state.range(0) == 3) {  // the fast setting: sampled every 4 steps, moved every 16
        world.settings.erosionInterval = 4;
        world.settings.erosionMoveInterval = 16;
    }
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

BENCHMARK(BM_CastleErosion)->Arg(1)->Arg(2)->Arg(3)->Arg(0)->Iterations(32)->Unit(benchmark::kMillisecond)->UseRealTime();

// The measure of the target, in one run: two castle worlds, erosion and deposition on
// (the scene's intervals unless the args say) and off, stepped alternately (one step of each per iteration, so the
// machine's load falls on both alike). overhead_*_pct = 100 (on / off - 1) of the whole step's
// time: over the step medians, the means, and the medians over frames (two steps, the scene's
// 30 fps at 1/60 s; with the surfaces stepped every second step the frame median and the mean
// are the cost per simulated time, the step median picks one kind of step). Also the fluid
// stage's mean on and off (the sediment transport and the re-sampled solid cost it). With the
// interval 4 the frames are still pairs of steps: use the mean there.
// The two worlds of BM_CastleErosionOverhead stepped `steps` times each after `warm` steps, per
// benchmark iteration (so one iteration can be the whole scene); counters as documented there.
void castleOverhead(benchmark::State& state, int threads, int interval, int move, int warm, int steps) {
    setThreadCount(threads);
    SceneDef def[2];
    World world[2];
    for (int w = 0; w < 2; ++w) {
        if (std::string err = loadNamedScene("sand_castle", SceneLoadOptions{}, SceneBuildOptions{}, &def[w],
                                             &world[w]);
            !err.empty()) {
            state.SkipWithError(err.c_str());
            return;
        }
        world[w].settings.erosion = world[w].settings.deposition = w == 0;
        if (interval > 0) world[w].settings.erosionInterval = interval;
        if (move > 0) world[w].settings.erosionMoveInterval = move;
        for (int i = 0; i < warm; ++i) world[w].step(def[w].timeStep);
    }
    std::vector<double> total[2], fluid[2];
    double stages[2][4] = {};  // erosion, mesh, measures, pieces (sums, ms)
    for (auto _ : state)
        for (int i = 0; i < steps; ++i)
            for (int w = 0; w < 2; ++w) {
                world[w].step(def[w].timeStep);
                const StepProfile& p = world[w].profile();
                total[w].push_back(p.total);
                fluid[w].push_back(p.fluid);
                stages[w][0] += p.erosion;
                stages[w][1] += p.mesh;
                stages[w][2] += p.measures;
                stages[w][3] += p.pieces;
            }
    auto mean = [](const std::vector<double>& v) {
        double t = 0.0;
        for (double x : v) t += x;
        return t / std::max<size_t>(v.size(), 1);
    };
    auto frames = [](const std::vector<double>& v) {
        std::vector<double> f;
        for (size_t i = 1; i < v.size(); i += 2) f.push_back(v[i] + v[i - 1]);
        return f;
    };
    auto pct = [](double on, double off) { return 100.0 * (on / std::max(off, 1e-9) - 1.0); };
    state.counters["step_on_ms"] = medianOf(total[0]);
    state.counters["step_off_ms"] = medianOf(total[1]);
    state.counters["step_on_mean_ms"] = mean(total[0]);
    state.counters["step_off_mean_ms"] = mean(total[1]);
    state.counters["fluid_on_mean_ms"] = mean(fluid[0]);
    state.counters["fluid_off_mean_ms"] = mean(fluid[1]);
    state.counters["overhead_median_pct"] = pct(medianOf(total[0]), medianOf(total[1]));
    state.counters["overhead_mean_pct"] = pct(mean(total[0]), mean(total[1]));
    state.counters["overhead_frame_median_pct"] = pct(medianOf(frames(total[0])), medianOf(frames(total[1])));
    // The other stages' extra cost per step (means, on - off, ms): where the overhead goes.
    const double n = double(std::max<size_t>(total[0].size(), 1));
    const char* names[4] = {"d_erosion_ms", "d_mesh_ms", "d_measures_ms", "d_pieces_ms"};
    for (int t = 0; t < 4; ++t) state.counters[names[t]] = (stages[0][t] - stages[1][t]) / n;
    state.counters["eroded_kg"] = world[0].totals().erodedMass;
}

void BM_CastleErosionOverhead(benchmark::State& state) {
    castleOverhead(state, int(state.range(0)), int(state.range(1)), int(state.range(2)), 30, 1);
}

// Args: threads (2, the target's machine; 1, less sensitive to a loaded machine), the erosion's
// sample interval and move interval (0: the scene's: the castle ships 8 and 8, the speeds sampled
// and the surfaces moved every eighth step, within ~5% of every step's eroded mass,
// scripts/erosion-intervals.sh; 2, 2: the World's default; 4, 16: the fast setting; 4, 4: sampled
// and moved every fourth step). With the surfaces moved every 4, 8 or 16 steps the step median
// shows a step without a move: use the mean (64 iterations: 8 moves at 8 / 8).
BENCHMARK(BM_CastleErosionOverhead)
    ->Args({2, 0, 0})
    ->Args({1, 0, 0})
    ->Args({2, 2, 2})
    ->Args({2, 4, 16})
    ->Args({1, 4, 16})
    ->Args({1, 4, 4})
    ->Iterations(64)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The same measure over the whole bundled castle run (its 240 frames of two steps: 480 steps,
// the first 30 as above before the clock), not only the 64 steps after the wave first reaches
// it: one iteration is the whole run. Args: threads. The overhead over the run is what a headless
// render of the preset pays; BM_CastleErosionOverhead's window is its most expensive second (the
// first moves grow the sites and the scratch, the first pieces break off).
void BM_CastleErosionOverheadRun(benchmark::State& state) {
    castleOverhead(state, int(state.range(0)), 0, 0, 30, 450);
}
BENCHMARK(BM_CastleErosionOverheadRun)->Arg(2)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// computeErosionSpeed alone on a wet sphere (issue 25): a 112^3 level set (radius 0.3 m, about
// 29k interface cells, all wet and eroding), the liquid as 64^3 MAC grids of a smooth flow with
// a tau_c map (the velocity-bound cut-off runs). Arg: threads. For instruction counts (callgrind)
// and A/B of the shear sampling, free of the fluid step.
void BM_ErosionSpeedWetSphere(benchmark::State& state) {
    setThreadCount(int(state.range(0)));
    const int n = 112;
    const GridShape shape{Vec3i(n), Vec3(0.0f), 1.0f / float(n)};
    LevelSet ls(shape, 4.0f);
    const float w = ls.bandWidth();
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                ls.phi.at(i, j, k) =
                    std::clamp(glm::length(shape.cellCenter(i, j, k) - Vec3(0.5f)) - 0.3f, -w, w);
    ls.updateActiveBricks();
    const int m = 64;
    const float fh = 1.2f / float(m);
    const Vec3 fo(-0.1f);
    ScalarGrid u[3], phi(GridShape{Vec3i(m), fo, fh}, -0.1f);
    LiquidGrids grids;
    for (int a = 0; a < 3; ++a) {
        Vec3i size(m);
        size[a] += 1;
        Vec3 o = fo;
        o[a] -= 0.5f * fh;
        u[a].reset(GridShape{size, o, fh}, 0.0f);
        for (int k = 0; k < size.z; ++k)
            for (int j = 0; j < size.y; ++j)
                for (int i = 0; i < size.x; ++i) {
                    const Vec3 p = u[a].shape().cellCenter(i, j, k);
                    u[a].at(i, j, k) = 0.5f * std::sin(3.0f * p[(a + 1) % 3] + float(a)) *
                                       std::cos(2.0f * p[(a + 2) % 3]);
                }
        grids.velocity[a] = &u[a];
    }
    grids.liquidPhi = &phi;
    LiquidSampler liquid;
    liquid.cellSize = fh;
    liquid.grids = &grids;
    const ScalarGrid tauC(shape, 1.0f);
    ErosionMaterial mat;
    mat.K = 1.0f;
    mat.m = 0.5f;
    mat.k = 4e-3f;
    mat.a = 1.0f;
    mat.criticalShearStress = 1.0f;
    RigidBody body;
    body.dynamic = false;
    ScalarGrid speed;
    SurfaceSpeedScratch scratch;
    ErosionSpeedStats st;
    for (auto _ : state) {
        st = computeErosionSpeed(mat, ls, body, liquid, &tauC, SpeedWrite::Overwrite, &speed,
                                 &scratch);
        benchmark::DoNotOptimize(speed.data().data());
    }
    state.counters["wet_cells"] = double(st.wetCells);
    state.counters["eroding_cells"] = double(st.erodingCells);
}

BENCHMARK(BM_ErosionSpeedWetSphere)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
