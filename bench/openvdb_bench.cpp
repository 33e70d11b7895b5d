// The same corrosion step with OpenVDB (Debian libopenvdb-dev), for comparison with
// levelset_bench.cpp: LevelSetAdvection with the velocity -F n, LevelSetTracker (renormalise the
// narrow band), volumeToMesh. Same starting field, voxel size and speed field (bench_shapes.h); OpenVDB
// runs on TBB with the same two cores. Like Corrode's, each benchmark does its work once before
// timing (TBB's threads and the allocator's pools are then warm).
#include <benchmark/benchmark.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/GridOperators.h>
#include <openvdb/tools/LevelSetAdvect.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/LevelSetTracker.h>
#include <openvdb/tools/VolumeToMesh.h>

#include "bench_shapes.h"
#include "levelset_pipelines.h"

namespace {

using namespace corrode::bench;
using openvdb::FloatGrid;
using openvdb::Vec3SGrid;
using corrode::ScalarGrid;

struct VdbCase {
    FloatGrid::Ptr grid;
    Vec3SGrid::Ptr velocity;  // -F n on the band, from the initial surface
};

// The same starting field as Corrode's benchmarks (startField): every band cell (|phi| < 3 h)
// copied into a level-set grid whose voxel (i, j, k) sits at Corrode's cell centre (i, j, k).
FloatGrid::Ptr makeShape(Shape s, int resolution) {
    openvdb::initialize();
    const corrode::LevelSet& ls = startField(s, resolution);
    const float h = ls.spacing();
    const float w = ls.bandWidth();
    FloatGrid::Ptr grid = FloatGrid::create(w);
    const corrode::Vec3 c0 = ls.shape().cellCenter(0, 0, 0);
    openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
    xform->postTranslate(openvdb::Vec3d(c0.x, c0.y, c0.z));
    grid->setTransform(xform);
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    FloatGrid::Accessor acc = grid->getAccessor();
    const corrode::Vec3i n = ls.shape().size;
    for (int k = 0; k < n.z; ++k)
        for (int j = 0; j < n.y; ++j)
            for (int i = 0; i < n.x; ++i) {
                const float v = ls.phi.at(i, j, k);
                if (std::abs(v) < w) acc.setValue(openvdb::Coord(i, j, k), v);
            }
    openvdb::tools::signedFloodFill(grid->tree());  // inactive tiles inside read -w
    return grid;
}

VdbCase makeCase(Shape s, int resolution) {
    VdbCase c;
    c.grid = makeShape(s, resolution);
    // Velocity field V = -F n: moves the surface inward at speed F (paper eq 2 with a normal speed).
    Vec3SGrid::Ptr grad = openvdb::tools::gradient(*c.grid);
    for (auto it = grad->beginValueOn(); it; ++it) {
        const openvdb::Vec3d w = grad->indexToWorld(it.getCoord());
        openvdb::Vec3s n = *it;
        const float len = n.length();
        if (len > 1e-6f) n /= len;
        const float f = corrosionSpeed(corrode::Vec3(float(w.x()), float(w.y()), float(w.z())));
        it.setValue(-f * n);
    }
    c.velocity = grad;
    return c;
}

using Field = openvdb::tools::DiscreteField<Vec3SGrid>;

void advect(VdbCase& c, float dt) {
    Field field(*c.velocity);
    openvdb::tools::LevelSetAdvection<FloatGrid, Field> advection(*c.grid, field);
    advection.setSpatialScheme(openvdb::math::HJWENO5_BIAS);
    advection.setTemporalScheme(openvdb::math::TVD_RK3);
    advection.setTrackerSpatialScheme(openvdb::math::FIRST_BIAS);
    advection.setTrackerTemporalScheme(openvdb::math::TVD_RK1);
    advection.advect(0.0f, dt);
}

void track(VdbCase& c) {
    openvdb::tools::LevelSetTracker<FloatGrid> tracker(*c.grid);
    tracker.setSpatialScheme(openvdb::math::FIRST_BIAS);
    tracker.setTemporalScheme(openvdb::math::TVD_RK1);
    tracker.setNormCount(1);
    tracker.normalize();
}

size_t mesh(const VdbCase& c) {
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec3I> tris;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*c.grid, points, tris, quads, 0.0);
    return tris.size() + 2 * quads.size();
}

void report(benchmark::State& state, const VdbCase& c) {
    state.counters["band_voxels"] = double(c.grid->activeVoxelCount());
}

// The eikonal error of a benchmark's last result, as counters (the same measure on both sides).
void reportAccuracy(benchmark::State& state, const openvdb::FloatGrid& grid, Shape s, int res) {
    const Accuracy a = measureAccuracy(vdbToGrid(grid, startField(s, res).shape()), s, Speed::Varying, 1);
    state.counters["eikonal_mean"] = a.eikonalMean;
    state.counters["eikonal_p95"] = a.eikonalP95;
}

void BM_Step_OpenVDB(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const float dt = stepDt(res);
    // advect() renormalises the band after its sub-steps itself (its tracker); a second
    // renormalisation after it would be work Corrode's step does not do.
    {
        VdbCase c = makeCase(s, res);  // the first frame
        advect(c, dt);
        benchmark::DoNotOptimize(mesh(c));
    }
    VdbCase last;
    for (auto _ : state) {
        state.PauseTiming();
        VdbCase c = makeCase(s, res);  // fresh shape each iteration: same work every time
        state.ResumeTiming();
        advect(c, dt);
        benchmark::DoNotOptimize(mesh(c));
        state.PauseTiming();
        last = std::move(c);
        state.ResumeTiming();
    }
    reportAccuracy(state, *last.grid, s, res);  // accuracy beside the time
}

// Advection with its own tracking (OpenVDB cannot advect without it): paired with
// BM_AdvectTracked_Corrode, Corrode's advection plus its reinitialization.
void BM_AdvectTracked_OpenVDB(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    const float dt = stepDt(res);
    VdbCase proto = makeCase(s, res);
    {
        VdbCase c{proto.grid->deepCopy(), proto.velocity};  // the first frame
        advect(c, dt);
    }
    VdbCase last;
    for (auto _ : state) {
        state.PauseTiming();
        VdbCase c{proto.grid->deepCopy(), proto.velocity};
        state.ResumeTiming();
        advect(c, dt);
        state.PauseTiming();
        last = std::move(c);
        state.ResumeTiming();
    }
    report(state, proto);
    reportAccuracy(state, *last.grid, s, res);
}

// One renormalisation of the field after one advection, as BM_Reinit_Corrode.
void BM_Reinit_OpenVDB(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    VdbCase proto = makeCase(s, res);
    advect(proto, stepDt(res));
    {
        VdbCase c{proto.grid->deepCopy(), proto.velocity};  // the first frame
        track(c);
    }
    VdbCase last;
    for (auto _ : state) {
        state.PauseTiming();
        VdbCase c{proto.grid->deepCopy(), proto.velocity};
        state.ResumeTiming();
        track(c);
        state.PauseTiming();
        last = std::move(c);
        state.ResumeTiming();
    }
    reportAccuracy(state, *last.grid, s, res);
}

void BM_Mesh_OpenVDB(benchmark::State& state, Shape s) {
    const int res = int(state.range(0));
    VdbCase c = makeCase(s, res);
    size_t tris = mesh(c);  // the first frame
    for (auto _ : state) tris = mesh(c);
    state.counters["triangles"] = double(tris);
}

// 40 steps of a sphere shrinking at a constant speed, with the accuracy beside the time (pairs
// with BM_Accuracy40_Corrode): radius error against r0 - F t and eikonal error, in cells.
void BM_Accuracy40_OpenVDB(benchmark::State& state) {
    const int res = int(state.range(0));
    ScalarGrid phi;
    for (auto _ : state) phi = runOpenVdb(Shape::Sphere, res, Speed::Constant, 40);
    const Accuracy a = measureAccuracy(phi, Shape::Sphere, Speed::Constant, 40);
    state.counters["radius_err_cells"] = a.radiusError;
    state.counters["eikonal_mean"] = a.eikonalMean;
    state.counters["eikonal_p95"] = a.eikonalP95;
}
BENCHMARK(BM_Accuracy40_OpenVDB)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

#define CORRODE_VDB_BENCH(fn, shape, label)                                       \
    BENCHMARK_CAPTURE(fn, label, shape)->Arg(64)->Arg(128)->Arg(256)              \
        ->Unit(benchmark::kMillisecond)->UseRealTime()

CORRODE_VDB_BENCH(BM_Step_OpenVDB, Shape::Sphere, sphere);
CORRODE_VDB_BENCH(BM_Step_OpenVDB, Shape::Blobs, blobs);
CORRODE_VDB_BENCH(BM_AdvectTracked_OpenVDB, Shape::Sphere, sphere);
CORRODE_VDB_BENCH(BM_AdvectTracked_OpenVDB, Shape::Blobs, blobs);
CORRODE_VDB_BENCH(BM_Reinit_OpenVDB, Shape::Sphere, sphere);
CORRODE_VDB_BENCH(BM_Reinit_OpenVDB, Shape::Blobs, blobs);
CORRODE_VDB_BENCH(BM_Mesh_OpenVDB, Shape::Sphere, sphere);
CORRODE_VDB_BENCH(BM_Mesh_OpenVDB, Shape::Blobs, blobs);

}  // namespace
