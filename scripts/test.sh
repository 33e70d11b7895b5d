#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to every test: installs what is missing, builds,
# and runs the whole ctest suite (unit, render, app labels).
#   scripts/test.sh              Release build in build/
#   scripts/test.sh --sanitize   AddressSanitizer + UBSan build in build-asan/
#   scripts/test.sh -L unit      extra arguments go to ctest
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/build"
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
if [[ ${1:-} == --sanitize ]]; then
  shift
  build="$root/build-asan"
  # -O1 -g1: the sanitizers' usual setting (line tables for the reports), quicker to build than -O2 -g.
  cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" -DCORRODE_SANITIZE=ON
              -DCORRODE_BUILD_BENCH=OFF)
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
ctest --output-on-failure -j"$(nproc)" --timeout 600 "$@"
