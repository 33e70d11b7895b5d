// The bubbles' step cost (issue 26): BubbleSystem::step of a step of 1/60 s (one demo frame) for
// N bubbles in a liquid of 64 x 32 x 64 cells (h = 1/64 m), filled to 0.45 m of its 0.5 m, with a
// swirling flow (a vortex about the vertical axis plus an upwelling) so every bubble samples a
// moving field; a solid column stands in the middle (its level set in the fluid's solid phi), so
// the bubbles that touch it slide.
//
//   BM_BubblesStep/bubbles:10000/sorted:0    the target: at most 1 ms per step (median) on 2
//                                            cores; bubbles in random order (the worst case)
//   BM_BubblesStep/bubbles:10000/sorted:1    the same bubbles sorted by cell, the order a film's
//                                            bubbles are made in
//   BM_BubblesStep/bubbles:100000/sorted:0
//
// Each iteration starts from the same bubbles (copied in untimed; the step is timed by hand), so
// the count stays N. Counter step_ms: the median per-step wall time; bubbles: N. Run:
//   build/bench/corrode_bench --benchmark_filter=Bubbles
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "core/parallel.h"
#include "fluid/bubbles.h"

namespace {

using namespace corrode;

double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t m = v.size() / 2;
    return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

void BM_BubblesStep(benchmark::State& state) {
    const int64_t count = state.range(0);
    if (!std::getenv("CORRODE_BENCH_THREADS")) setThreadCount(2);
    FluidConfig c;
    c.resolution = Vec3i(64, 32, 64);
    c.spacing = 1.0f / 64.0f;
    FluidSettings fs;
    FluidState fluid;
    std::vector<std::function<float(const Vec3&)>> liquid = {[](const Vec3& p) { return p.y - 0.45f; }};
    resetFluid(c, fs, liquid, &fluid);
    // A swirl about the tank's axis and an upwelling, on the faces.
    const Vec3 centre(0.5f, 0.0f, 0.5f);
    for (int axis = 0; axis < 3; ++axis) {
        ScalarGrid& g = fluid.mac.component(axis);
        const GridShape& s = g.shape();
        for (int k = 0; k < s.size.z; ++k)
            for (int j = 0; j < s.size.y; ++j)
                for (int i = 0; i < s.size.x; ++i) {
                    const Vec3 p = s.cellCenter(i, j, k) - centre;
                    const Vec3 swirl(-p.z, 0.0f, p.x);
                    const float up = 0.05f * std::cos(6.0f * p.x) * std::cos(6.0f * p.z);
                    g.at(i, j, k) = axis == 1 ? up : 0.3f * swirl[axis];
                }
    }
    // Hydrostatic pressure (the radius reads it) and a solid column of radius 0.08 m.
    fluid.pressure.reset(fluid.cells, 0.0f);
    fluid.solidPhi.reset(fluid.cells, 1.0f);
    for (int k = 0; k < 64; ++k)
        for (int j = 0; j < 32; ++j)
            for (int i = 0; i < 64; ++i) {
                const Vec3 p = fluid.cells.cellCenter(i, j, k);
                fluid.pressure.at(i, j, k) = std::max(0.0f, 1000.0f * 9.81f * (0.45f - p.y));
                fluid.solidPhi.at(i, j, k) = std::hypot(p.x - 0.5f, p.z - 0.5f) - 0.08f;
            }
    BubbleSettings bs;
    bs.maxBubbles = int(count);
    BubbleSystem start;
    uint32_t rng = 12345u;
    auto rnd = [&rng] {
        rng = rng * 1664525u + 1013904223u;
        return float(rng >> 8) * (1.0f / 16777216.0f);
    };
    while (int64_t(start.size()) < count) {
        const Vec3 p(0.02f + 0.96f * rnd(), 0.01f + 0.42f * rnd(), 0.02f + 0.96f * rnd());
        if (std::hypot(p.x - 0.5f, p.z - 0.5f) < 0.09f) continue;
        start.spawn(bs, fs, fluid, p, 2e-7f, 293.15f);
    }
    if (state.range(1) == 1) {
        // Sorted by cell (z, y, x): the order bubbles spawned from a film have (neighbours in
        // memory are neighbours in space), against the random order's cache misses.
        std::vector<size_t> order(start.size());
        for (size_t i = 0; i < order.size(); ++i) order[i] = i;
        auto key = [&](size_t i) {
            const Vec3 p = start.position[i] * 64.0f;
            return (int64_t(p.z) * 64 + int64_t(p.y)) * 64 + int64_t(p.x);
        };
        std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return key(a) < key(b); });
        BubbleSystem sorted;
        for (size_t i : order) sorted.spawn(bs, fs, fluid, start.position[i], start.moles[i], start.temperature[i]);
        start = sorted;
    }
    BubbleSystem work = start;
    std::vector<double> ms;
    int64_t popped = 0;
    for (auto _ : state) {
        work.position = start.position;
        work.velocity = start.velocity;
        work.moles = start.moles;
        work.temperature = start.temperature;
        work.radius = start.radius;
        const auto t0 = std::chrono::steady_clock::now();
        const BubbleStats st = work.step(bs, fs, fluid, 1.0f / 60.0f);
        const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        state.SetIterationTime(t);
        ms.push_back(1e3 * t);
        popped = st.popped;
        benchmark::DoNotOptimize(work.position.data());
    }
    state.counters["step_ms"] = median(ms);
    state.counters["bubbles"] = double(count);
    state.counters["popped"] = double(popped);
    state.counters["threads"] = threadCount();
}
BENCHMARK(BM_BubblesStep)
    ->ArgNames({"bubbles", "sorted"})
    ->Args({10000, 0})
    ->Args({10000, 1})
    ->Args({100000, 0})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace
