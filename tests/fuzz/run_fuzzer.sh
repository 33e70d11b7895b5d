#!/usr/bin/env bash
# Runs one libFuzzer harness for ctest (tests/fuzz/CMakeLists.txt, issue 28).
#   run_fuzzer.sh FUZZER SEED_DIR WORK_DIR 0         replays every seed once (fuzz_seeds.NAME)
#   run_fuzzer.sh FUZZER SEED_DIR WORK_DIR SECONDS   fuzzes for SECONDS from the seeds (fuzz.NAME)
# New inputs go to WORK_DIR/corpus, findings to WORK_DIR/findings. A crash, leak, timeout (10 s
# for one input) or more than 2 GiB fails the test and prints the reproducer: the input's path,
# its bytes in base64, and the command that replays it.
set -u
fuzzer=$1 seeds=$2 work=$3 seconds=$4
# Leaks are findings here (the suite's ASAN_OPTIONS turns them off for Mesa's sake).
export ASAN_OPTIONS=detect_leaks=1:allocator_may_return_null=0:abort_on_error=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
limits=(-rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10)
mkdir -p "$work/corpus" "$work/findings"
rm -f "$work/findings"/crash-* "$work/findings"/leak-* "$work/findings"/timeout-* "$work/findings"/oom-* \
      "$work/findings"/slow-unit-*
if [[ $seconds == 0 ]]; then
    "$fuzzer" "${limits[@]}" -artifact_prefix="$work/findings/" "$seeds"/* > "$work/log.txt" 2>&1
else
    "$fuzzer" "${limits[@]}" -artifact_prefix="$work/findings/" -max_total_time="$seconds" -print_final_stats=1 \
        "$work/corpus" "$seeds" > "$work/log.txt" 2>&1
fi
rc=$?
grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::new_units_added|stat::peak_rss_mb)|^Executed " \
    "$work/log.txt" | tr '\n' ' '
echo
if [[ $rc -ne 0 ]]; then
    tail -60 "$work/log.txt"
    for f in "$work/findings"/*; do
        [[ -f $f ]] || continue
        echo "=== FUZZER FINDING (rc $rc): $f ($(stat -c %s "$f") bytes), base64:"
        head -c 65536 "$f" | base64 -w 100
        echo "=== replay: $fuzzer $f"
        echo "=== make it a regression test (tests/engine/scene/hostile_input_test.cpp) and add it to $seeds"
    done
    exit 1
fi
exit 0
