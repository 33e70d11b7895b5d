#!/usr/bin/env bash
# Bubbles through `corrode run` (issue 26, figure 1): a bath under water makes bubbles; the gas
# ledger in stats.jsonl closes; a bad bubbles value exits 2 naming the JSON path; a checkpoint
# with bubbles resumes bitwise (stats identical, timings aside); 1 and 2 threads agree.
#   bubbles_run_test.sh CORRODE SCENE
set -u
corrode=$1
scene=$2
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
strip() { sed 's/,"timings_ms":{[^}]*}//' "$1"; }
same() {  # same WHAT A B
    if diff <(strip "$2") <(strip "$3") > "$tmp/diff"; then echo "ok: $1"; else echo "FAIL: $1"; head -c 600 "$tmp/diff"; fail=1; fi
}
out=$("$corrode" run --scene "$scene" --frames 1 --render-every 0 --no-progress --out "$tmp/bad" \
    --set bubbles.moles_per_bubble=0 2>&1); rc=$?
if [[ $rc -eq 2 ]] && grep -q "bubbles\.moles_per_bubble" <<<"$out"; then echo "ok: bad moles_per_bubble -> 2"
else echo "FAIL: bad moles_per_bubble -> rc $rc: $out"; fail=1; fi
common=(--scene "$scene" --render-every 0 --no-progress --set fluid.resolution=24)
"$corrode" run "${common[@]}" --frames 16 --checkpoint-every 8 --out "$tmp/a" > /dev/null || { echo "FAIL: run"; fail=1; }
python3 - "$tmp/a/stats.jsonl" <<'PY' || fail=1
import json, sys
t = [json.loads(l) for l in open(sys.argv[1])][-1]["totals"]
parts = t["gas_in_films"] + t["gas_in_bubbles"] + t["gas_popped"] + t["gas_to_air"] + t["gas_dissolved"]
res = t["gas_produced"] - parts
print("frame 15: gas produced %.6g mol, in films %.4g, in bubbles %.4g (%d alive), popped %.4g, to air %.4g; residual %.3g"
      % (t["gas_produced"], t["gas_in_films"], t["gas_in_bubbles"], t["bubbles"], t["gas_popped"], t["gas_to_air"], res))
ok = t["bubbles"] > 100 and t["gas_popped"] > 0 and t["gas_to_air"] > 0 and abs(res) <= 0.005 * t["gas_produced"]
sys.exit(0 if ok else 1)
PY
"$corrode" run --resume "$tmp/a/checkpoints/frame_00007.ckpt" --frames 16 --no-progress --out "$tmp/b" > /dev/null ||
    { echo "FAIL: resume"; fail=1; }
same "resume with bubbles in the checkpoint" <(tail -n 8 "$tmp/a/stats.jsonl") "$tmp/b/stats.jsonl"
"$corrode" run "${common[@]}" --frames 16 --threads 1 --out "$tmp/c" > /dev/null || { echo "FAIL: 1 thread"; fail=1; }
same "1 and 2 threads" "$tmp/a/stats.jsonl" "$tmp/c/stats.jsonl"
exit $fail
