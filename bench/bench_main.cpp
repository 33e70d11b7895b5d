// Corrode benchmarks (Google Benchmark). Run: build/bench/corrode_bench
#include <benchmark/benchmark.h>

#include "core/parallel.h"

static void BM_ParallelForOverhead(benchmark::State& state) {
    for (auto _ : state) {
        corrode::parallelFor(0, 1024, 64, [](int64_t, int64_t) {});
    }
}
BENCHMARK(BM_ParallelForOverhead);

BENCHMARK_MAIN();
