// corrode_step_probe: the benchmarks' whole-surface corrosion step (levelset_bench.cpp's Step),
// run N times on a fresh copy of the start field, printing the median time of each stage, a hash
// of the result (phi bit patterns and brick flags, FNV-1a) and one of the mesh (positions,
// normals, indices), so that a refactor that must not change results can be checked bitwise, and
// two builds timed in turn. With two resolutions (128,256) the two steps run in turn, run by run,
// and it also prints the median of the paired runs' time ratios (the cost of doubling the
// resolution, with the machine's slow spells falling on both).
//   corrode_step_probe [RESOLUTION=128[,RESOLUTION2]] [THREADS=2] [sphere|blobs] [N=20]
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bench_shapes.h"
#include "core/parallel.h"
#include "levelset/advect.h"
#include "levelset/kernels.h"
#include "levelset/reinit.h"
#include "mesh/marching_cubes.h"

namespace {

using namespace corrode;
using namespace corrode::bench;

double nowMs() {
    return std::chrono::duration<double, std::milli>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

// FNV-1a over 32-bit words; floats by their bit patterns.
struct Fnv {
    uint64_t h = 1469598103934665603ull;
    void mix(uint32_t x) { h = (h ^ x) * 1099511628211ull; }
    void mix(float v) {
        uint32_t bits;
        std::memcpy(&bits, &v, sizeof(bits));
        mix(bits);
    }
};

uint64_t resultHash(const LevelSet& ls) {
    Fnv f;
    for (float v : ls.phi.data()) f.mix(v);
    for (int64_t b = 0; b < ls.bricks.brickCount(); ++b) f.mix(uint32_t(ls.bricks.flags(b)));
    return f.h;
}

// The mesh's positions, normals and indices.
uint64_t meshHash(const TriMesh& mesh) {
    Fnv f;
    for (const std::vector<Vec3>* v : {&mesh.positions, &mesh.normals})
        for (const Vec3& p : *v)
            for (int a = 0; a < 3; ++a) f.mix(p[a]);
    for (uint32_t i : mesh.indices) f.mix(i);
    return f.h;
}

int usage(const char* why) {
    std::fprintf(stderr,
                 "corrode_step_probe: %s\nusage: corrode_step_probe [RESOLUTION=128[,RESOLUTION2]] "
                 "[THREADS=2] [sphere|blobs] [N=20]\n",
                 why);
    return 2;
}

// One resolution's step: its start field (with a mesher in sync, as in the benchmark), the
// scratch buffers it reuses, and the stage times of each run.
struct Case {
    int res = 0;
    LevelSet start;
    ScalarGrid speed;
    BrickMesher startMesher;
    AdvectScratch advectScratch;
    ReinitScratch reinitScratch;
    LevelSet ls;          // each run's copy of the start field (assigned, as in the benchmark)
    BrickMesher mesher;
    std::vector<double> step, advect, reinit, mesh;
    uint64_t hash = 0, meshHashValue = 0;
    int sweeps = 0;
    int64_t triangles = 0;

    Case(Shape shape, int resolution) : res(resolution) {
        start = startField(shape, res);
        speed = corrosionSpeedGrid(start.shape());
        startMesher.update(&start);
    }

    void run(bool first) {
        AdvectSettings settings;
        settings.scheme = AdvectScheme::Weno5Rk3;
        ls = start;
        mesher = startMesher;
        const double t0 = nowMs();
        advectNormal(speed, stepDt(res), settings, &ls, &advectScratch);
        const double t1 = nowMs();
        reinitialize(&ls, &reinitScratch);
        const double t2 = nowMs();
        mesher.update(&ls);
        const double t3 = nowMs();
        step.push_back(t3 - t0);
        advect.push_back(t1 - t0);
        reinit.push_back(t2 - t1);
        mesh.push_back(t3 - t2);
        if (first) {
            hash = resultHash(ls);
            meshHashValue = meshHash(mesher.mesh());
            sweeps = reinitScratch.sweeps;
            triangles = int64_t(mesher.mesh().triangleCount());
        }
    }
};

// Median over the runs of b's time over a's (runs taken in turn, so a slow spell of the machine
// falls on both).
double pairedRatio(const std::vector<double>& a, const std::vector<double>& b) {
    std::vector<double> r;
    for (size_t i = 0; i < a.size() && i < b.size(); ++i) r.push_back(b[i] / a[i]);
    return median(r);
}

}  // namespace

int main(int argc, char** argv) {
    const std::string resArg = argc > 1 ? argv[1] : "128";
    const int threads = argc > 2 ? std::atoi(argv[2]) : 2;
    const std::string shapeArg = argc > 3 ? argv[3] : "sphere";
    const int n = argc > 4 ? std::atoi(argv[4]) : 20;
    std::vector<int> resolutions;
    for (size_t b = 0; b <= resArg.size();) {
        const size_t e = std::min(resArg.find(',', b), resArg.size());
        resolutions.push_back(std::atoi(resArg.substr(b, e - b).c_str()));
        b = e + 1;
    }
    if (resolutions.size() > 2) return usage("give one resolution or two, as 128,256");
    for (int res : resolutions)
        if (res < 16 || res > 1024) return usage("RESOLUTION must be in [16, 1024]");
    if (threads < 1 || threads > 64) return usage("THREADS must be in [1, 64]");
    if (shapeArg != "sphere" && shapeArg != "blobs") return usage("the shape is sphere or blobs");
    if (n < 1) return usage("N must be at least 1");
    const Shape shape = shapeArg == "blobs" ? Shape::Blobs : Shape::Sphere;
    setThreadCount(threads);

    std::vector<Case> cases;
    cases.reserve(resolutions.size());
    for (int res : resolutions) cases.emplace_back(shape, res);
    // Two resolutions run in turn, run by run.
    for (int it = 0; it < n; ++it)
        for (Case& c : cases) c.run(it == 0);
    for (const Case& c : cases)
        std::printf("%s %d^3, %d threads, %d runs: step %.2f ms (advect %.2f, reinit %.2f, mesh "
                    "%.2f; medians) | sweeps %d, triangles %lld, result hash %016llx, mesh hash "
                    "%016llx, %s kernels\n",
                    shapeName(shape), c.res, threads, n, median(c.step), median(c.advect),
                    median(c.reinit), median(c.mesh), c.sweeps,
                    static_cast<long long>(c.triangles), static_cast<unsigned long long>(c.hash),
                    static_cast<unsigned long long>(c.meshHashValue),
                    wideKernelsEnabled() ? "16-lane" : "8-lane");
    if (cases.size() == 2) {
        const Case &a = cases[0], &b = cases[1];
        std::printf("%d^3 / %d^3, median of the paired runs' ratios: step %.2f (advect %.2f, "
                    "reinit %.2f, mesh %.2f)\n",
                    b.res, a.res, pairedRatio(a.step, b.step), pairedRatio(a.advect, b.advect),
                    pairedRatio(a.reinit, b.reinit), pairedRatio(a.mesh, b.mesh));
    }
    return 0;
}
