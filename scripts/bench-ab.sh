#!/usr/bin/env bash
# Compares benchmark binaries on a noisy machine: runs them in turn, ROUNDS times, each run a
# median of 3 repetitions, and prints for every benchmark the median and the minimum over the
# rounds per binary, and the ratio of each binary's median to the first one's. Running them in
# turn, not one after the other, lets the machine's slow spells hit both alike.
#   scripts/bench-ab.sh [-f FILTER] [-r ROUNDS] BIN_A BIN_B [BIN_C ...]
# Example (the build at the last commit against the working tree's):
#   git worktree add /tmp/base HEAD && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release
#   cmake --build /tmp/base/build -j2 --target corrode_bench && cmake --build build -j2 --target corrode_bench
#   scripts/bench-ab.sh -f 'Step_Corrode/.*/128' -r 5 /tmp/base/build/bench/corrode_bench build/bench/corrode_bench
set -euo pipefail
filter=. rounds=3
while getopts "f:r:h" opt; do
  case $opt in
    f) filter=$OPTARG ;;
    r) rounds=$OPTARG ;;
    *) sed -n '2,10p' "$0"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
if (( $# < 2 )); then
  echo "bench-ab.sh: needs two or more benchmark binaries (see --help)" >&2
  exit 2
fi
for bin in "$@"; do
  [[ -x $bin ]] || { echo "bench-ab.sh: $bin is not an executable" >&2; exit 2; }
done
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for ((round = 1; round <= rounds; ++round)); do
  index=0
  for bin in "$@"; do
    index=$((index + 1))
    echo "[bench-ab] round $round/$rounds: $bin" >&2
    "$bin" --benchmark_filter="$filter" --benchmark_repetitions=3 \
      --benchmark_report_aggregates_only=true --benchmark_format=json \
      > "$out/$index.$round.json"
  done
done
python3 - "$out" "$@" <<'PY'
import collections, glob, json, os, statistics, sys
folder, bins = sys.argv[1], sys.argv[2:]
times = collections.defaultdict(lambda: collections.defaultdict(list))
order = []
for path in sorted(glob.glob(os.path.join(folder, "*.json"))):
    index = int(os.path.basename(path).split(".")[0]) - 1
    for b in json.load(open(path))["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        name = b["run_name"].replace("/real_time", "")
        if name not in order:
            order.append(name)
        times[name][index].append((b["real_time"], b["time_unit"]))
print("%-44s %-4s %10s %10s %7s  binary" % ("benchmark", "", "median", "min", "ratio"))
for name in order:
    base = None
    for index, bin in enumerate(bins):
        runs = times[name].get(index, [])
        if not runs:
            continue
        values = [t for t, _ in runs]
        med = statistics.median(values)
        base = med if base is None else base
        print("%-44s %-4s %10.3f %10.3f %7.3f  %s" % (name if index == 0 else "", runs[0][1], med,
              min(values), med / base, bin))
PY
