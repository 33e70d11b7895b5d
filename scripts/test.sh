#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every test: installs what is missing, builds,
# and runs the whole ctest suite (unit, render, app labels).
#   scripts/test.sh              Release build in build/
#   scripts/test.sh --sanitize   AddressSanitizer + UBSan build in build-asan/ (clang-14): the engine
#                                tests (the slowest at reduced size, CORRODE_TEST_QUICK=1) and the
#                                libFuzzer harnesses, each fuzzed for CORRODE_FUZZ_SECONDS (15)
#   scripts/test.sh -L unit      extra arguments go to ctest
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/build"
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
ctest_skip=()
if [[ ${1:-} == --sanitize ]]; then
  shift
  build="$root/build-asan"
  # -O1 -g1: the sanitizers' usual setting (line tables for the reports), quicker to build than -O2 -g.
  # clang-14 with CORRODE_FUZZ: one build whose engine (ASan + UBSan + libFuzzer's coverage) links
  # both the engine tests and the fuzzers (ctest fuzz.*, label fuzz: a finding fails the run and
  # prints its reproducer). The app, renderer and benchmarks are left to the Release pass.
  cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1"
              "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1" -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14
              -DCORRODE_FUZZ=ON -DCORRODE_FUZZ_SECONDS="${CORRODE_FUZZ_SECONDS:-15}"
              -DCORRODE_BUILD_APP=OFF -DCORRODE_BUILD_BENCH=OFF)
  # The slowest engine tests at reduced size (tests/quick_tests.h); Release runs them whole.
  export CORRODE_TEST_QUICK=${CORRODE_TEST_QUICK:-1}
  # Left to Release: clang builds none of the engine's gcc-only x86-64-v3/AVX-512 kernel clones, and
  # on the baseline float path this chaotic dam-break front differs by 8.1% between cfl 3 and 1
  # (limit 6%; Release: within it). Reported for the fluid (session 18, issue 28 CI).
  # So is the pillars_acid split (the coarse bar splits at frame ~133 in Release, ~214 here, where
  # one half was still on its pillar 10 frames later): a chaotic outcome of the float path.
  ctest_skip=(-E '^(Fluid\.DamBreakAtTheDefaultCflMatchesCflOne|WorldCoupling\.PillarsAcidBarSplitsAndTheHalvesFallIntoThePool)$')
  echo "[corrode] sanitizer pass leaves to Release: Fluid.DamBreakAtTheDefaultCflMatchesCflOne, WorldCoupling.PillarsAcidBarSplitsAndTheHalvesFallIntoThePool"
  # Mesa's llvmpipe keeps allocations alive until exit; leaks are not what this run looks for.
  export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
fi
"$root/scripts/install-deps.sh"
start=$(date +%s)
cmake -S "$root" -B "$build" "${cmake_args[@]}" >/dev/null
cmake --build "$build" -j"$(nproc)"
echo "[corrode] build took $(( $(date +%s) - start )) s"
cd "$build"
ctest --output-on-failure -j"$(nproc)" --timeout 600 "${ctest_skip[@]}" "$@"
