#!/usr/bin/env bash
# Runs the libFuzzer harnesses of tests/fuzz (issue 28) for a given time each.
#
#   scripts/fuzz.sh [SECONDS] [NAME...]     (default 60 s each; names: scene obj checkpoint replay)
#
# Builds them first in build-fuzz/ with clang-14 and -DCORRODE_FUZZ=ON (ccache when present). CI runs
# each for 15 s in the sanitizer build instead (scripts/test.sh --sanitize, ctest -L fuzz).
# Each fuzzer starts from its seed corpus tests/fuzz/corpus/NAME (read only: new inputs go to
# build-fuzz/corpus/NAME, which later runs reuse) under a 2 GiB RSS limit, one job at a time.
# A crash, a leak, a timeout (10 s for one input) or the RSS limit stops that fuzzer and leaves
# the input in build-fuzz/findings/NAME/; the script then exits 1. Turn every finding into a
# regression test (tests/engine/scene/hostile_input_test.cpp) and add its input to the seeds.
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
seconds=${1:-60}
shift || true
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(scene obj checkpoint replay)
build=$root/build-fuzz
launcher=()
command -v ccache > /dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
# -O2 with assertions and line tables (an assertion a hostile input reaches is a finding too).
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O2 -g1" \
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O2 -g1" -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
    -DCORRODE_FUZZ=ON -DCORRODE_BUILD_APP=OFF -DCORRODE_BUILD_TESTS=OFF -DCORRODE_BUILD_BENCH=OFF "${launcher[@]}" > /dev/null ||
    { echo "fuzz.sh: cmake failed"; exit 2; }
targets=()
for n in "${names[@]}"; do targets+=(--target "corrode_fuzz_$n"); done
cmake --build "$build" "${targets[@]}" -j"${FUZZ_BUILD_JOBS:-2}" > "$build/fuzz-build.log" 2>&1 ||
    { tail -20 "$build/fuzz-build.log"; echo "fuzz.sh: build failed"; exit 2; }
status=0
for n in "${names[@]}"; do
    mkdir -p "$build/corpus/$n" "$build/findings/$n"
    echo "fuzz.sh: $n for ${seconds} s"
    ( cd "$build/findings/$n" &&
      ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
      "$build/tests/fuzz/corrode_fuzz_$n" -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
          -print_final_stats=1 "$build/corpus/$n" "$root/tests/fuzz/corpus/$n" ) > "$build/findings/$n/log.txt" 2>&1
    rc=$?
    grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb)" "$build/findings/$n/log.txt" | tr '\n' ' '
    echo
    if [[ $rc -ne 0 ]]; then
        echo "fuzz.sh: $n FOUND SOMETHING (rc $rc): see $build/findings/$n/log.txt and the crash-*/leak-*/timeout-*/oom-* file there"
        grep -E "ERROR|SUMMARY|==[0-9]+==" "$build/findings/$n/log.txt" | head -5
        status=1
    fi
done
exit $status
