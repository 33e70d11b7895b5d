// Corrode benchmarks (Google Benchmark). Run: build/bench/corrode_bench
// Names read Operation_Library/shape/resolution so that pairs line up, e.g.
//   BM_Step_Corrode/sphere/128  vs  BM_Step_OpenVDB/sphere/128
//
// CORRODE_BENCH_THREADS=n runs the engine's parallel loops on n threads (default: every core).
// With n = 1 the CPU time column is the whole work, which on a machine shared with other jobs is a
// steadier figure than the wall time.
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "core/parallel.h"

int main(int argc, char** argv) {
    if (const char* threads = std::getenv("CORRODE_BENCH_THREADS"))
        corrode::setThreadCount(std::atoi(threads));
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
