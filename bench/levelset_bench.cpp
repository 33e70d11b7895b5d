// Corrode's whole-surface corrosion step and each of its stages, for comparison with
// openvdb_bench.cpp on the same starting field, voxel size and speed field (bench_shapes.h):
//   Step    = advect (WENO5 + TVD-RK3, CFL sub-steps) + reinitialize + re-mesh the changed bricks
//   Advect  = advectNormal alone (no OpenVDB pair: OpenVDB's advection always tracks)
//   AdvectTracked = advectNormal + reinitialize (pairs with OpenVDB's advection, which
//             renormalises its band itself)
//   Reinit  = reinitialize alone (after one advection, so there is work to do)
//   Mesh    = full marching cubes of the surface (every surface brick dirty)
// Each benchmark does its work once before timing, as a simulation's first frame does: the
// scratch buffers and meshes then have their size, and every timed iteration is a later frame
// (Google Benchmark averages a repetition's iterations, and at 256^3 a repetition holds only
// about 18, so one first frame's allocations and page faults would add several percent).
#include <benchmark/benchmark.h>

#include "bench_shapes.h"
#include "levelset_pipelines.h"
#include "core/parallel.h"
#include "levelset/advect.h"
#include "levelset/reinit.h"
#include "mesh/marching_cubes.h"

namespace {

using namespace corrode;
using namespace corrode::bench;

struct CorrodeCase {
    LevelSet levelSet;
    ScalarGrid speed;
    BrickMesher mesher;
};

CorrodeCase makeCase(Shape s, int resolution) {
    CorrodeCase c;
    c.levelSet = startField(s, resolution);  // band half-width 3, as OpenVDB's default
    c.speed = corrosionSpeedGrid(c.levelSet.shape());
    c.mesher.update(&c.levelSet);  // the mesher starts in sync with the surface
    return c;
}

AdvectSettings stepSettings() {
    AdvectSettings a;
    a.scheme = AdvectScheme::Weno5Rk3;
    return a;
}

// The eikonal error of a benchmark's last result, as counters (the same measure on both sides).
void reportAccuracy(benchmark::State& state, const ScalarGrid& phi, Shape s) {
    const Accuracy a = measureAccuracy(phi, s, Speed::Varying, 1);
    state.counters["eikonal_mean"] = a.eikonalMean;
    state.counters["eikonal_p95"] = a.eikonalP95;
}

void BM_Step_Corrode(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const CorrodeCase proto = makeCase(s, res);
    const float dt = stepDt(res);
    AdvectScratch advectScratch;
    ReinitScratch reinitScratch;
    CorrodeCase c = proto;
    int64_t remeshed = 0;
    advectNormal(c.speed, dt, stepSettings(), &c.levelSet, &advectScratch);  // the first frame
    reinitialize(&c.levelSet, &reinitScratch);
    c.mesher.update(&c.levelSet);
    for (auto _ : state) {
        state.PauseTiming();
        c.levelSet = proto.levelSet;  // same work every iteration
        c.mesher = proto.mesher;
        state.ResumeTiming();
        advectNormal(c.speed, dt, stepSettings(), &c.levelSet, &advectScratch);
        reinitialize(&c.levelSet, &reinitScratch);
        c.mesher.update(&c.levelSet);
        remeshed = c.mesher.remeshedBrickCount();
    }
    state.counters["remeshed_bricks"] = double(remeshed);
    state.counters["triangles"] = double(c.mesher.mesh().triangleCount());
    reportAccuracy(state, c.levelSet.phi, s);  // accuracy beside the time
}

void BM_Advect_Corrode(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const CorrodeCase proto = makeCase(s, res);
    const float dt = stepDt(res);
    AdvectScratch scratch;
    LevelSet ls = proto.levelSet;
    advectNormal(proto.speed, dt, stepSettings(), &ls, &scratch);  // the first frame
    for (auto _ : state) {
        state.PauseTiming();
        ls = proto.levelSet;
        state.ResumeTiming();
        advectNormal(proto.speed, dt, stepSettings(), &ls, &scratch);
    }
    state.counters["active_bricks"] = double(proto.levelSet.bricks.count(BrickMask::Active));
}

void BM_AdvectTracked_Corrode(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const CorrodeCase proto = makeCase(s, res);
    const float dt = stepDt(res);
    AdvectScratch scratch;
    ReinitScratch reinitScratch;
    LevelSet ls = proto.levelSet;
    advectNormal(proto.speed, dt, stepSettings(), &ls, &scratch);  // the first frame
    reinitialize(&ls, &reinitScratch);
    for (auto _ : state) {
        state.PauseTiming();
        ls = proto.levelSet;
        state.ResumeTiming();
        advectNormal(proto.speed, dt, stepSettings(), &ls, &scratch);
        reinitialize(&ls, &reinitScratch);
    }
    reportAccuracy(state, ls.phi, s);
}

// 40 steps of a sphere shrinking at a constant speed (levelset_pipelines.h), with the accuracy
// beside the time: pairs with BM_Accuracy40_OpenVDB.
void BM_Accuracy40_Corrode(benchmark::State& state) {
    const int res = int(state.range(0));
    ScalarGrid phi;
    for (auto _ : state) phi = runCorrode(Shape::Sphere, res, Speed::Constant, 40);
    const Accuracy a = measureAccuracy(phi, Shape::Sphere, Speed::Constant, 40);
    state.counters["radius_err_cells"] = a.radiusError;
    state.counters["eikonal_mean"] = a.eikonalMean;
    state.counters["eikonal_p95"] = a.eikonalP95;
}
BENCHMARK(BM_Accuracy40_Corrode)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_Reinit_Corrode(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    CorrodeCase proto = makeCase(s, res);
    advectNormal(proto.speed, stepDt(res), stepSettings(), &proto.levelSet);
    ReinitScratch scratch;
    LevelSet ls = proto.levelSet;
    reinitialize(&ls, &scratch);  // the first frame
    for (auto _ : state) {
        state.PauseTiming();
        ls = proto.levelSet;
        state.ResumeTiming();
        reinitialize(&ls, &scratch);
    }
    reportAccuracy(state, ls.phi, s);
    state.counters["sweeps"] = double(scratch.sweeps);
    state.counters["visited_bricks"] = double(scratch.bricks.size());
    state.counters["active_bricks"] = double(proto.levelSet.bricks.count(BrickMask::Active));
}

void BM_Mesh_Corrode(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const CorrodeCase proto = makeCase(s, res);
    BrickMesher mesher;
    {
        LevelSet ls = proto.levelSet;  // the first frame
        ls.bricks.setAll(BrickMask::Dirty);
        mesher.update(&ls);
    }
    for (auto _ : state) {
        state.PauseTiming();
        LevelSet ls = proto.levelSet;
        ls.bricks.setAll(BrickMask::Dirty);
        state.ResumeTiming();
        mesher.update(&ls);
    }
    state.counters["triangles"] = double(mesher.mesh().triangleCount());
}

#define CORRODE_LS_BENCH(fn, shape, label)                                        \
    BENCHMARK_CAPTURE(fn, label, shape)->Arg(64)->Arg(128)->Arg(256)              \
        ->Unit(benchmark::kMillisecond)->UseRealTime()

CORRODE_LS_BENCH(BM_Step_Corrode, Shape::Sphere, sphere);
CORRODE_LS_BENCH(BM_Step_Corrode, Shape::Blobs, blobs);
CORRODE_LS_BENCH(BM_Advect_Corrode, Shape::Sphere, sphere);
CORRODE_LS_BENCH(BM_Advect_Corrode, Shape::Blobs, blobs);
CORRODE_LS_BENCH(BM_AdvectTracked_Corrode, Shape::Sphere, sphere);
CORRODE_LS_BENCH(BM_AdvectTracked_Corrode, Shape::Blobs, blobs);
CORRODE_LS_BENCH(BM_Reinit_Corrode, Shape::Sphere, sphere);
CORRODE_LS_BENCH(BM_Reinit_Corrode, Shape::Blobs, blobs);
CORRODE_LS_BENCH(BM_Mesh_Corrode, Shape::Sphere, sphere);
CORRODE_LS_BENCH(BM_Mesh_Corrode, Shape::Blobs, blobs);

}  // namespace
