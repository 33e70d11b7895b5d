#!/usr/bin/env bash
# SIGINT / SIGTERM during a run: the current frame's files are finished, a checkpoint is
# written, the exit code is 130 / 143, no temporary file is left, and the run resumes.
set -u
corrode=$1
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for sig in INT TERM; do
    out="$tmp/$sig"
    "$corrode" run --scene showcase --no-progress --render-every 0 --frames 100000 --checkpoint-every 1000 --mesh-every 1 \
        --set solids[0].resolution=24 --set solids[1].resolution=16 --out "$out" > "$tmp/$sig.log" 2>&1 &
    pid=$!
    for i in $(seq 1 200); do  # wait for a few frames
        [[ -s "$out/stats.jsonl" && $(wc -l < "$out/stats.jsonl") -ge 3 ]] && break
        sleep 0.1
    done
    kill -s "$sig" "$pid"
    wait "$pid"; rc=$?
    want=$([[ $sig == INT ]] && echo 130 || echo 143)
    cat "$tmp/$sig.log"
    [[ $rc -eq $want ]] || { echo "FAIL: SIG$sig -> rc $rc, want $want"; fail=1; }
    grep -q "interrupted by SIG$sig" "$tmp/$sig.log" || { echo "FAIL: no interruption message"; fail=1; }
    find "$out" -name '*.tmp' | grep -q . && { echo "FAIL: temporary files left after SIG$sig"; fail=1; }
    ckpt=$(ls "$out"/checkpoints/*.ckpt 2>/dev/null | tail -1)
    [[ -n "$ckpt" ]] || { echo "FAIL: no checkpoint after SIG$sig"; fail=1; continue; }
    frames=$(wc -l < "$out/stats.jsonl")
    # Every stats line is whole, and the last frame's meshes are there.
    last=$((frames - 1))
    [[ -s "$out/meshes/$(printf 'frame_%05d' $last)_torus.ply" ]] || { echo "FAIL: meshes of the last frame"; fail=1; }
    "$corrode" run --no-progress --render-every 0 --resume "$ckpt" --frames $((frames + 2)) --out "$out" > /dev/null ||
        { echo "FAIL: resume after SIG$sig"; fail=1; }
    [[ $(wc -l < "$out/stats.jsonl") -eq $((frames + 2)) ]] || { echo "FAIL: stats after resume"; fail=1; }
done
exit $fail
