#!/usr/bin/env bash
# Instructions per warm call of each stage of the level-set step (advectNormal, reinitialize,
# BrickMesher::update), counted by valgrind's callgrind: a figure that does not move with the
# machine's load, for comparing two builds where timings are too noisy to tell a few percent.
# Runs corrode_step_probe single-threaded twice, for N and 2N steps, and divides the difference
# of each stage's inclusive count by N, so the start field's cold calls drop out.
#   scripts/step-instructions.sh [-n N] PROBE [RESOLUTION=128] [sphere|blobs]
# Example: scripts/step-instructions.sh build/bench/corrode_step_probe 128 sphere
# (about a minute at 128^3 for the default N = 3; needs valgrind).
set -euo pipefail
steps=3
while getopts "n:h" opt; do
  case $opt in
    n) steps=$OPTARG ;;
    *) sed -n '2,9p' "$0"; exit 2 ;;
  esac
done
shift $((OPTIND - 1))
if (( $# < 1 )); then
  echo "step-instructions.sh: needs the corrode_step_probe binary (see -h)" >&2
  exit 2
fi
probe=$1 res=${2:-128} shape=${3:-sphere}
[[ -x $probe ]] || { echo "step-instructions.sh: $probe is not an executable" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "step-instructions.sh: valgrind is not installed" >&2; exit 2; }
[[ $steps =~ ^[1-9][0-9]*$ ]] || { echo "step-instructions.sh: -n needs a positive count" >&2; exit 2; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for n in "$steps" $((2 * steps)); do
  valgrind --tool=callgrind --callgrind-out-file="$out/cg.$n" "$probe" "$res" 1 "$shape" "$n" \
    > "$out/probe.$n" 2> "$out/valgrind.$n" ||
    { echo "step-instructions.sh: $probe failed:" >&2; cat "$out/valgrind.$n" >&2; exit 1; }
done
# Inclusive count of the stage whose symbol matches $1, in file $2.
stage() {
  callgrind_annotate --inclusive=yes "$2" 2>/dev/null | grep -E "$1" | head -1 | awk '{gsub(",", "", $1); print $1}'
}
printf '%s, %s %s^3, per warm call (callgrind, %d vs %d steps):\n' "$probe" "$shape" "$res" \
  "$steps" $((2 * steps))
total=0
for s in "advect:corrode::advectNormal\(" "reinit:corrode::reinitialize\(corrode::LevelSet\*, corrode::ReinitScratch\*\) " \
         "mesh:corrode::BrickMesher::update\(corrode::LevelSet\*\)"; do
  name=${s%%:*} pattern=${s#*:}
  a=$(stage "$pattern" "$out/cg.$steps") b=$(stage "$pattern" "$out/cg.$((2 * steps))")
  if [[ -z $a || -z $b ]]; then
    echo "step-instructions.sh: no '$name' in the profile (symbols stripped?)" >&2
    exit 1
  fi
  per=$(( (b - a) / steps ))
  total=$((total + per))
  awk -v n="$name" -v c="$per" 'BEGIN { printf "  %-7s %8.2f M instructions\n", n, c / 1e6 }'
done
awk -v c="$total" 'BEGIN { printf "  %-7s %8.2f M instructions\n", "step", c / 1e6 }'
grep -o 'result hash [0-9a-f]*, mesh hash [0-9a-f]*' "$out/probe.$steps" | sed 's/^/  /' || true
