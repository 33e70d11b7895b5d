// corrode_castle_probe: the sand castle preset (as BM_CastleErosionOverhead) with erosion and
// deposition on or off, stepped 1/60 s at a time, printing per step the stage times (ms) and the
// process CPU time, at the end the medians, the eroded mass and a hash of the solids' phi and the
// fluid's sediment (FNV-1a of the bit patterns), so that two builds can be checked bitwise.
//   corrode_castle_probe [EROSION=1] [THREADS=1] [STEPS=46] [FIRST=30 LAST=45 (steps instrumented)]
//                        [INTERVAL=0 (the World's WorldSettings::erosionInterval; else 1..8)]
//                        [MOVE=0 (the World's WorldSettings::erosionMoveInterval; else 1..16)]
// CORRODE_PROBE_SCENE=statue (or shore, any bundled scene) probes that scene instead; the end line
// then also gives the number of bodies (pieces).
// Under callgrind the steps FIRST..LAST are the ones instrumented:
//   valgrind --tool=callgrind --instr-atstart=no corrode_castle_probe 1 1 46 30 45
// with CORRODE_PROBE_DUMP_EACH_STEP=1 one callgrind file per instrumented step. With
// CORRODE_PROBE_TIMESTAMPS=1 each step prints "TS step seconds" (CLOCK_MONOTONIC) first, for
// `perf record -k CLOCK_MONOTONIC` and `perf report --time A,B` over a range of steps. Each step
// line also gives the page faults (minor) the step took.
#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "scene/scene_json.h"
#include "scene/scene_load.h"
#include "world.h"

#include "probe_util.h"

using namespace corrode_probe;

int main(int argc, char** argv) {
    using namespace corrode;
    const bool erosion = argc > 1 ? std::atoi(argv[1]) != 0 : true;
    const int threads = argc > 2 ? std::atoi(argv[2]) : 1;
    const int steps = argc > 3 ? std::atoi(argv[3]) : 46;
    const int first = argc > 4 ? std::atoi(argv[4]) : 30;
    const int last = argc > 5 ? std::atoi(argv[5]) : 45;
    const int interval = argc > 6 ? std::atoi(argv[6]) : 0;
    const int move = argc > 7 ? std::atoi(argv[7]) : 0;
    setThreadCount(threads);
    SceneDef def;
    World world;
    const char* sceneEnv = std::getenv("CORRODE_PROBE_SCENE");
    const std::string scene = sceneEnv && *sceneEnv ? sceneEnv : "sand_castle";
    if (std::string err = loadNamedScene(scene, SceneLoadOptions{}, SceneBuildOptions{}, &def, &world);
        !err.empty()) {
        std::fprintf(stderr, "%s\n", err.c_str());
        return 2;
    }
    world.settings.erosion = world.settings.deposition = erosion;
    if (interval > 0) world.settings.erosionInterval = interval;
    if (move > 0) world.settings.erosionMoveInterval = move;
    std::vector<double> total, cpu, fluid, ero;
    const bool dumpEachStep = std::getenv("CORRODE_PROBE_DUMP_EACH_STEP") != nullptr;  // callgrind: one file a step
    const bool stamps = std::getenv("CORRODE_PROBE_TIMESTAMPS") != nullptr;  // CLOCK_MONOTONIC at each step's start
    for (int i = 0; i < steps; ++i) {
        if (i == first) CALLGRIND_START_INSTRUMENTATION;
        const double c0 = cpuMs();
        if (stamps) {
            timespec ts{};
            clock_gettime(CLOCK_MONOTONIC, &ts);
            std::printf("TS %d %ld.%09ld\n", i, (long)ts.tv_sec, ts.tv_nsec);
        }
        rusage ru0{}, ru1{};
        getrusage(RUSAGE_SELF, &ru0);
        world.step(def.timeStep);
        const double c = cpuMs() - c0;
        getrusage(RUSAGE_SELF, &ru1);
        const long faults = ru1.ru_minflt - ru0.ru_minflt;
        if (i == last) CALLGRIND_STOP_INSTRUMENTATION;
        if (dumpEachStep && i >= first && i <= last) CALLGRIND_DUMP_STATS;
        const StepProfile& p = world.profile();
        if (i >= first && (last < 0 || i <= last)) {
            total.push_back(p.total);
            cpu.push_back(c);
            fluid.push_back(p.fluid);
            ero.push_back(p.erosion);
            std::printf("step %3d total %7.2f cpu %7.2f fluid %6.2f erosion %6.2f mesh %6.2f measures %6.2f"
                        " pieces %6.2f rigid %6.2f bubbles %6.2f faults %5ld", i, p.total, c, p.fluid, p.erosion,
                        p.mesh, p.measures, p.pieces, p.rigid, p.bubbles, faults);
            if (erosion && !world.bodies().empty()) {
                // The castle's surface step: Active and source bricks, moving bricks, sites, changed.
                const Body& b = world.bodies()[0];
                int64_t active = 0, sources = 0, nonzero = 0;
                for (int64_t q = 0; q < b.levelSet.bricks.brickCount(); ++q) active += b.levelSet.bricks.active(q);
                for (uint8_t v : b.erosion.speedScratch.sources) sources += v;
                for (float v : b.erosion.speed.data()) nonzero += v != 0.0f;
                std::printf(" | sweeps %d", b.erosion.scratch.reinit.sweeps);
                std::printf(" | remeshed %lld surface bricks %lld", (long long)b.mesher.stats().remeshedBricks,
                            (long long)b.mesher.stats().surfaceBricks);
                std::printf(" | bricks %lld active %lld sources %lld moving %zu changed %zu sites %zu F!=0 %lld",
                            (long long)b.levelSet.bricks.brickCount(), (long long)active, (long long)sources,
                            b.erosion.scratch.moving.size(), b.erosion.scratch.changed.size(),
                            b.erosion.scratch.sites.size(), (long long)nonzero);
            }
            std::printf("\n");
        }
    }
    Fnv f;
    for (const Body& b : world.bodies())
        for (float v : b.levelSet.phi.data()) f.mix(v);
    Fnv s;
    for (float v : world.fluid().state.sediment.data()) s.mix(v);
    const WorldTotals t = world.totals();
    std::printf("interval %d move %d ", world.settings.erosionInterval, world.settings.erosionMoveInterval);
    std::printf("erosion %d threads %d: step median %.2f cpu median %.2f fluid %.2f erosion %.2f | eroded %.9g kg "
                "deposited %.9g suspended %.9g outflow %.9g | bodies %zu | phi hash %016llx sediment hash %016llx\n",
                int(erosion), threads, quantile(total, 0.5), quantile(cpu, 0.5), quantile(fluid, 0.5),
                quantile(ero, 0.5), t.erodedMass, t.depositedMass, t.suspendedMass, t.outflowMass,
                world.bodies().size(), (unsigned long long)f.h, (unsigned long long)s.h);
}
