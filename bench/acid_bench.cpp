// The acid demo's frame cost (issue 4): the wall preset (assets/scenes/wall.json, paper figure 7)
// with its solid resolution overridden, hit by a fixed stream of acid balls, timed one
// World::step (one demo frame at 60 Hz) per iteration while the stream keeps landing.
//
//   BM_AcidWall/128, BM_AcidWall/256   resolution = cells along the wall's longest axis
//
// Each iteration is one frame of the same deterministic run, so the frames differ (the hole
// grows); per-stage medians over the timed frames are reported as counters (ms):
//   chemistry_ms  reaction, acid and heat transport, mass ledger, acid carry (engine/chem)
//   advect_ms     speed extension and level-set motion (engine/levelset/advect)
//   reinit_ms     redistancing (engine/levelset/reinit)
//   remesh_ms     marching cubes of the changed bricks (engine/mesh)
//   other_ms      projectiles, measures, pieces, rigid (the last three also on their own:
//                 measures_ms, pieces_ms, rigid_ms)
//   frame_ms      the whole World::step (the benchmark's own time is its mean)
// Targets on 2 cores: frame_ms <= 4 at 128, <= 16 at 256. Run:
//   build/bench/corrode_bench --benchmark_filter=AcidWall
#include <benchmark/benchmark.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "scene/scene_load.h"
#include "scene/scene_json.h"
#include "scene/scene_registry.h"
#include "world.h"

namespace {

using namespace corrode;

constexpr float kDt = 1.0f / 60.0f;  // s, the demo's fixed step
constexpr int kWarmupFrames = 60;    // 1 s of shooting before timing: acid is on the wall
constexpr int kTimedFrames = 120;    // 2 s of shooting, timed
constexpr int kShotEvery = 6;        // frames between balls: 10 balls/s, the demo's stream

// The fixed stream: balls from 2.5 m in front of the wall, aimed at five points on its face in
// turn (world frame; the wall's face is the plane x = its half thickness, centred at y = 0.8).
Shot shotNumber(int n, double time) {
    static const Vec3 kAim[] = {
        {0.0f, 0.8f, 0.0f}, {0.0f, 0.85f, 0.08f}, {0.0f, 0.75f, -0.08f},
        {0.0f, 0.9f, -0.04f}, {0.0f, 0.7f, 0.04f}};
    const Vec3 aim = kAim[n % 5];
    Shot s;
    s.time = time;
    s.origin = Vec3(2.5f, aim.y + 0.1f, aim.z);
    s.direction = glm::normalize(aim - s.origin);
    s.params.speed = 20.0f;
    s.params.radius = 0.04f;
    s.params.acid = 2.0f;
    return s;
}

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

void BM_AcidWall(benchmark::State& state) {
    const int res = int(state.range(0));
    setThreadCount(2);
    SceneDef def;
    SceneLoadOptions opts;
    opts.overrides.push_back("solids[0].resolution=" + std::to_string(res));
    // The preset's own scripted shots are not played: the benchmark fires its fixed stream.
    SceneBuildOptions build;
    build.playShots = false;
    World world;
    if (std::string err = loadNamedScene("wall", opts, build, &def, &world); !err.empty()) {
        state.SkipWithError(err.c_str());
        return;
    }
    const double volume0 = world.totals().solidVolume;
    int frame = 0, shots = 0;
    auto stepFrame = [&]() {
        if (frame % kShotEvery == 0) world.fire(shotNumber(shots++, world.time()));
        world.step(kDt);
        ++frame;
    };
    for (int i = 0; i < kWarmupFrames; ++i) stepFrame();

    std::vector<double> chem, advect, reinit, mesh, other, total, measures, pieces, rigid;
    for (auto _ : state) {
        stepFrame();
        const StepProfile& p = world.profile();
        chem.push_back(p.chemistry);
        advect.push_back(p.advect);
        reinit.push_back(p.reinit);
        mesh.push_back(p.mesh);
        other.push_back(p.total - p.chemistry - p.advect - p.reinit - p.mesh);
        measures.push_back(p.measures);
        pieces.push_back(p.pieces);
        rigid.push_back(p.rigid);
        total.push_back(p.total);
    }
    const Body& wall = world.bodies().front();
    const Vec3i n = wall.levelSet.shape().size;
    state.counters["chemistry_ms"] = median(chem);
    state.counters["advect_ms"] = median(advect);
    state.counters["reinit_ms"] = median(reinit);
    state.counters["remesh_ms"] = median(mesh);
    state.counters["other_ms"] = median(other);
    state.counters["measures_ms"] = median(measures);
    state.counters["pieces_ms"] = median(pieces);
    state.counters["rigid_ms"] = median(rigid);
    state.counters["frame_ms"] = median(total);
    state.counters["frame_max_ms"] = *std::max_element(total.begin(), total.end());
    state.counters["cells_M"] = double(n.x) * n.y * n.z * 1e-6;
    state.counters["active_bricks"] = double(wall.levelSet.bricks.count(BrickMask::Active));
    state.counters["triangles"] = double(world.triangleCount());
    state.counters["acid_mol"] = world.totals().acid;
    state.counters["volume_lost_pct"] = 100.0 * (1.0 - world.totals().solidVolume / volume0);
}

BENCHMARK(BM_AcidWall)->Arg(128)->Arg(256)->Iterations(kTimedFrames)
    ->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
