#!/usr/bin/env bash
# Compares two builds of corrode_step_probe on a noisy machine: runs them in turn, PAIRS times
# (each run the median of RUNS steps), and prints each pair's stage times and the median over the
# pairs of NEW / BASE for the step and each stage. Running them in turn lets the machine's slow
# spells hit both alike; the ratio of a pair is far steadier than either time.
#   scripts/probe-ab.sh BASE_PROBE NEW_PROBE [RES=128] [sphere|blobs] [PAIRS=8] [RUNS=20]
# Example (the build at the last commit against the working tree's):
#   git worktree add /tmp/base HEAD && cmake -S /tmp/base -B /tmp/base/build -DCMAKE_BUILD_TYPE=Release
#   cmake --build /tmp/base/build -j2 --target corrode_step_probe
#   scripts/probe-ab.sh /tmp/base/build/bench/corrode_step_probe build/bench/corrode_step_probe 128 sphere
set -euo pipefail
if [[ $# -lt 2 ]]; then
  sed -n '2,10p' "$0"
  exit 2
fi
base=$1 new=$2 res=${3:-128} shape=${4:-sphere} pairs=${5:-8} runs=${6:-20}
for bin in "$base" "$new"; do
  [[ -x $bin ]] || { echo "probe-ab: $bin is not an executable" >&2; exit 2; }
done
# "step S ms (advect A, reinit R, mesh M; medians)" -> "S A R M"
times() { sed -n 's/.*step \([0-9.]*\) ms (advect \([0-9.]*\), reinit \([0-9.]*\), mesh \([0-9.]*\).*/\1 \2 \3 \4/p'; }
results=()
for ((i = 1; i <= pairs; ++i)); do
  a=$("$base" "$res" 2 "$shape" "$runs" | times)
  b=$("$new" "$res" 2 "$shape" "$runs" | times)
  [[ -n $a && -n $b ]] || { echo "probe-ab: a probe printed no step line" >&2; exit 1; }
  echo "pair $i: base $a | new $b  (step advect reinit mesh, ms)"
  results+=("$a $b")
done
printf '%s\n' "${results[@]}" | python3 -c '
import statistics, sys
rows = [list(map(float, line.split())) for line in sys.stdin if line.strip()]
ratios = [[r[4 + k] / r[k] for k in range(4)] for r in rows]
names = ["step", "advect", "reinit", "mesh"]
print("new / base, median of %d pairs: " % len(rows) +
      ", ".join("%s %.3f" % (n, statistics.median(q[k] for q in ratios)) for k, n in enumerate(names)) +
      " (step range %.3f-%.3f)" % (min(q[0] for q in ratios), max(q[0] for q in ratios)))
'
