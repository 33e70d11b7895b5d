#!/usr/bin/env bash
# Every physics test can fail (issue 30): builds the engine tests with each deliberate fault of
# engine/CMakeLists.txt's CORRODE_MUTANTS in turn (one compile definition on one file, so ccache
# or the build tree reuses every other object) and runs the engine suite against it. Each mutant
# must make the suite fail; a mutant that survives is a missing test.
#   scripts/mutants.sh               all mutants, build tree build-mutants/
#   scripts/mutants.sh NAME [NAME]   only those
# Exit 0 when every mutant was caught, 1 when one survived, 2 on a build error.
# Takes about a minute per mutant on 2 cores (the suite stops at its first failure).
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build="$root/build-mutants"
log="$build/mutants-build.log"
mkdir -p "$build"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
all=$(sed -n '/^set(CORRODE_MUTANTS/,/)/p' "$root/engine/CMakeLists.txt" | grep -o '[a-z_0-9]*:' | tr -d :)
names=("$@")
[[ ${#names[@]} -eq 0 ]] && read -r -a names <<< "$(echo $all)"
survived=0
for m in "${names[@]}"; do
    start=$(date +%s)
    if ! cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" -DCORRODE_BUILD_APP=OFF \
         -DCORRODE_BUILD_BENCH=OFF -DCORRODE_MUTANT="$m" >"$log" 2>&1 ||
       ! cmake --build "$build" --target corrode_engine_tests -j"$(nproc)" >>"$log" 2>&1; then
        echo "[mutants] $m: BUILD FAILED (see $log)"; exit 2
    fi
    out=$("$build/tests/corrode_engine_tests" --gtest_fail_fast --gtest_brief=1 2>&1)
    rc=$?
    first=$(grep -m1 '^\[  FAILED  \]' <<< "$out" | sed 's/^\[  FAILED  \] //')
    if [[ $rc -ne 0 ]]; then
        echo "[mutants] $m: caught by ${first:-a crash (exit $rc)} ($(( $(date +%s) - start )) s)"
    else
        echo "[mutants] $m: SURVIVED: no engine test fails with this fault"; survived=1
    fi
done
# Leave the tree without a fault, so a later build there is not a mutant by accident.
cmake -S "$root" -B "$build" -DCORRODE_MUTANT= >/dev/null 2>&1
exit $survived
