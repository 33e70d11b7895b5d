// Corrode benchmarks (Google Benchmark). Run: build/bench/corrode_bench
// Names read Operation_Library/shape/resolution so that pairs line up, e.g.
//   BM_Step_Corrode/sphere/128  vs  BM_Step_OpenVDB/sphere/128
#include <benchmark/benchmark.h>

BENCHMARK_MAIN();
