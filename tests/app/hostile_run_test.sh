#!/usr/bin/env bash
# `corrode run` against hostile but fair input and a full disk (issue 28): every case ends with
# a clear message and exit 2 (bad input) or 1 (the run could not go on), never a crash, a hang or
# exit 0 with nothing done; every file left under its final name is complete.
set -u
corrode=$1
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

expect() {  # expect CODE PATTERN -- ARGS...  (each run at most 60 s: a hang fails)
    local code=$1 pattern=$2; shift 3
    local out rc
    out=$(timeout 60 "$corrode" "$@" 2>&1); rc=$?
    if [[ $rc -ne $code ]] || ! grep -qF -- "$pattern" <<<"$out"; then
        echo "FAIL: corrode $* -> rc $rc (want $code), want '$pattern', output:"; echo "$out" | head -5 | cut -c1-300; fail=1
    else
        echo "ok ($rc): corrode ${*:1:4} ... : $(head -c 160 <<<"$out" | tr '\n' ' ')"
    fi
    # No raw bytes on the terminal, whatever the input.
    if LC_ALL=C grep -q '[^[:print:][:space:]]' <<<"$out"; then echo "FAIL: raw bytes in the output of corrode $*"; fail=1; fi
}
q="--render-every 0 --no-progress --frames 2"
ball='{ "name": "ball", "shape": { "type": "sphere", "radius": 0.3 }, "resolution": 16, "dynamic": true, "position": [0, 1, 0] }'
printf '{ "description": "t", "solids": [ %s ] }\n' "$ball" > "$tmp/ok.json"

# Nesting: 20,000 levels of CSG (a SIGSEGV before), and 40 (past the CSG limit of 32).
python3 - "$tmp" <<'EOF'
import sys
for depth, name in ((20000, "deep"), (40, "deep40")):
    s = '{"type": "union", "shapes": [' * depth + '{"type": "sphere", "radius": 0.1}' + ', {"type": "sphere", "radius": 0.1}]}' * depth
    open(f"{sys.argv[1]}/{name}.json", "w").write('{"description": "t", "solids": [{"shape": %s}]}' % s)
EOF
expect 2 "deep.json: solids[0].shape.shapes[0]" -- run --scene "$tmp/deep.json" $q --out "$tmp/o"
expect 2 "nest more than 100 levels deep" -- run --scene "$tmp/deep.json" $q --out "$tmp/o"
expect 2 "CSG shapes nest more than 32 levels deep" -- run --scene "$tmp/deep40.json" $q --out "$tmp/o"

# Paths that are not regular files, as a mesh, a replay, a checkpoint and a scene.
mkfifo "$tmp/fifo"
mkdir "$tmp/dir"
for p in "$tmp/dir:a folder" "$tmp/fifo:a FIFO" "/dev/zero:a character device"; do
    path=${p%%:*} kind=${p#*:}
    printf '{ "description": "t", "solids": [ { "name": "m", "mesh": "%s" } ] }\n' "$path" > "$tmp/mesh.json"
    expect 2 "solids[0].mesh: cannot open OBJ file '$path': is $kind, not an OBJ file" -- run --scene "$tmp/mesh.json" $q --out "$tmp/o"
    expect 2 "--replay $path: is $kind, not a replay file" -- run --scene "$tmp/ok.json" --replay "$path" $q --out "$tmp/o"
    expect 2 "checkpoint $path: is $kind, not a checkpoint file" -- run --resume "$path" $q --out "$tmp/o"
    expect 2 "$path: is $kind, not a scene file" -- run --scene "$path" $q --out "$tmp/o"
done

# Values inside the old ranges that broke the run downstream.
expect 2 "time_step: a frame of 1/fps" -- run --scene "$tmp/ok.json" --set time_step=1e-30 $q --out "$tmp/o"
expect 2 "solids[0].material.density: expected a number in [1, 30000]" -- run --scene "$tmp/ok.json" --set solids[0].material.density=1e-30 $q --out "$tmp/o"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1e29\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n' > "$tmp/far.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n' > "$tmp/flat.obj"
head -c 300 /dev/urandom > "$tmp/binary.obj"; printf '\x01\x02\xff' >> "$tmp/binary.obj"
for m in "far:vertex coordinate beyond +-1e4 m" "flat:encloses no volume" "binary:$tmp/binary.obj:"; do
    printf '{ "description": "t", "solids": [ { "name": "m", "mesh": "%s.obj" } ] }\n' "${m%%:*}" > "$tmp/m_${m%%:*}.json"
    expect 2 "${m#*:}" -- run --scene "$tmp/m_${m%%:*}.json" $q --out "$tmp/o"
done
# A state gone non-finite (injected by a test hook) ends the run with exit 1, whole lines kept.
CORRODE_TEST_POISON_FRAME=1 expect 1 "frame 1 (t = " -- run --scene "$tmp/ok.json" $q --frames 4 --out "$tmp/nf"
[[ $(wc -l < "$tmp/nf/stats.jsonl") -eq 1 ]] || { echo "FAIL: the non-finite run kept $(wc -l < "$tmp/nf/stats.jsonl") lines, want 1"; fail=1; }

# Replays: the scene's limits on every shot, and no nulls in stats.jsonl from an accepted one.
for line in "0.1 0 1 2 0 0 -1 8 0.03 3e38:acid 3e+38 mol is outside (0, 100]" "0.1 0 1 2 0 0 -1 8 1e30 0.02:radius 1e+30 m is outside (0, 1]"; do
    printf 'corrode-replay 1\n%s\n' "${line%%:*}" > "$tmp/bad.replay"
    expect 2 "${line#*:}" -- run --scene "$tmp/ok.json" --replay "$tmp/bad.replay" $q --out "$tmp/o"
done
printf 'corrode-replay 1\n0.0 0 1 2 0 0 -1 100 1 100\n' > "$tmp/max.replay"
expect 0 "wrote 10 frames" -- run --scene "$tmp/ok.json" --replay "$tmp/max.replay" $q --frames 10 --out "$tmp/max"
grep -q null "$tmp/max/stats.jsonl" && { echo "FAIL: null in stats.jsonl of the largest allowed shot"; fail=1; }

# The README's --set example on a bundled scene that does not set gravity.
expect 0 "wrote 2 frames of scene 'pillars'" -- run --scene pillars --set 'gravity[1]=-3.7' --set 'solids[0].resolution=24' \
    --set 'solids[1].resolution=24' --set 'solids[2].resolution=24' $q --out "$tmp/g"
grep -q '"gravity": \[' "$tmp/g/scene.json" && grep -A2 '"gravity"' "$tmp/g/scene.json" | grep -q -- '-3.7' ||
    { echo "FAIL: scene.json does not hold gravity[1] = -3.7"; fail=1; }

# A full disk. Each case runs the same frames on the full disk and on a roomy one: the run must
# stop with exit 1 naming a file, leave no temporary file, and every file it left under a final
# name must be byte-identical to the roomy run's (stats.jsonl: whole lines, each parseable).
full_disk_case() {  # full_disk_case LABEL DIR -- RUN ARGS (DIR is on the full filesystem)
    local label=$1 dir=$2; shift 3
    local out rc
    # Only corrode gets the file-size cap ($cap KiB, when set): not this script's own output.
    out=$(trap '' XFSZ; [[ -n ${cap:-} ]] && ulimit -f "$cap"; timeout 120 "$corrode" run "$@" --out "$dir" 2>&1); rc=$?
    if [[ $rc -ne 1 ]] || ! grep -qE "cannot (write|append|rename|create)|write failed" <<<"$out"; then
        echo "FAIL: $label: rc $rc (want 1, a message naming the file):"; echo "$out" | tail -3; fail=1; return
    fi
    echo "ok: $label: $(grep -E "cannot|failed" <<<"$out" | head -1 | cut -c1-200)"
    if find "$dir" -name '*.tmp' | grep -q .; then echo "FAIL: $label: temporary files left: $(find "$dir" -name '*.tmp')"; fail=1; fi
    python3 - "$dir/stats.jsonl" <<'EOF' || { echo "FAIL: $label: stats.jsonl has a broken line"; fail=1; }
import json, os, sys
data = open(sys.argv[1], "rb").read() if os.path.exists(sys.argv[1]) else b""
assert data == b"" or data.endswith(b"\n"), "half a line at the end"
for line in data.splitlines():
    json.loads(line)
EOF
    local f
    while IFS= read -r f; do
        local rel=${f#"$dir"/}
        [[ $rel == stats.jsonl ]] && continue
        if [[ $rel == *.vdb ]]; then  # OpenVDB writes a random UUID (36 characters) into each file
            local diff
            diff=$(cmp -l "$f" "$tmp/roomy/$rel" 2>&1 | wc -l)
            [[ $(stat -c %s "$f") -eq $(stat -c %s "$tmp/roomy/$rel") && $diff -le 36 ]] ||
                { echo "FAIL: $label: $rel differs from the roomy run's beyond its UUID (incomplete?)"; fail=1; }
        else
            cmp -s "$f" "$tmp/roomy/$rel" || { echo "FAIL: $label: $rel differs from the roomy run's (incomplete?)"; fail=1; }
        fi
    done < <(find "$dir" -type f)
}
base=(--scene pillars --set 'solids[0].resolution=32' --set 'solids[1].resolution=32' --set 'solids[2].resolution=32'
      --no-progress --frames 6 --size 160x120)
run_args=("${base[@]}" --vdb-every 1 --mesh-every 1 --checkpoint-every 1 --render-every 0)
"$corrode" run "${base[@]}" --vdb-every 1 --mesh-every 1 --checkpoint-every 1 --render-every 0 \
    --out "$tmp/roomy" > /dev/null 2>&1 || { echo "FAIL: the roomy run failed"; fail=1; }
"$corrode" run "${base[@]}" --render-every 1 --no-video --size 640x480 --out "$tmp/roomy_png" > /dev/null 2>&1 ||
    { echo "FAIL: the roomy PNG run failed"; fail=1; }
cp "$tmp"/roomy_png/*.png "$tmp/roomy/"
# (a) Files capped by RLIMIT_FSIZE (SIGXFSZ ignored, so a write past it fails with EFBIG): each
#     writer's failure path in turn, without privileges.
cases=("stats.jsonl:6:--render-every 0"
       "meshes:30:--render-every 0 --mesh-every 1"
       "VDB:40:--render-every 0 --vdb-every 1"
       "checkpoints:100:--render-every 0 --checkpoint-every 1"
       "PNG:12:--render-every 1 --no-video --size 640x480"
       "everything:400:--render-every 0 --vdb-every 1 --mesh-every 1 --checkpoint-every 1")
for c in "${cases[@]}"; do
    IFS=: read -r label cap extra <<<"$c"
    # shellcheck disable=SC2086
    full_disk_case "$label, files capped at ${cap} KiB" "$tmp/cap_$label" -- "${base[@]}" $extra
done
cap=
# (b) A real full filesystem: a small tmpfs in a private mount namespace, when one can be made.
if unshare -rm true 2>/dev/null; then
    export -f full_disk_case
    for size in 300k 1200k; do
        unshare -rm bash -c "mount -t tmpfs -o size=$size tmpfs '$tmp/dir' && fail=0 && tmp='$tmp' corrode='$corrode' \
            full_disk_case 'tmpfs of $size' '$tmp/dir/out' -- $(printf '%q ' "${run_args[@]}") && exit \$fail" || fail=1
    done
else
    echo "skip: no private mount namespace here for a tmpfs (the file-size-limit cases above cover the writers)"
fi

exit $fail
