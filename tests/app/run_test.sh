#!/usr/bin/env bash
# `corrode run`: every bundled scene runs; a table of malformed scene files and arguments, each
# with its exit code and message; the outputs a run promises (stats, meshes, VDB, probes, PNGs).
set -u
corrode=$1
assets=$2
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

expect() {  # expect CODE PATTERN -- ARGS...
    local code=$1 pattern=$2; shift 3
    local out rc
    out=$("$corrode" "$@" 2>&1); rc=$?
    if [[ $rc -ne $code ]] || ! grep -qF -- "$pattern" <<<"$out"; then
        echo "FAIL: corrode $* -> rc $rc (want $code), want '$pattern', output:"; echo "$out" | head -5; fail=1
    else
        echo "ok ($rc): corrode ${*:1:6} ..."
    fi
}
scene() {  # scene NAME SOLID-JSON [EXTRA-TOP-LEVEL-JSON]: writes $tmp/NAME.json
    printf '{\n  "description": "test",\n%s  "solids": [\n%s\n  ]\n}\n' "${3:-}" "$2" > "$tmp/$1.json"
}
q="--render-every 0 --no-progress --frames 2 --out $tmp/o"
ball='{ "name": "ball", "shape": { "type": "sphere", "radius": 0.3 }, "resolution": 24, "dynamic": true }'

# Every bundled scene, coarse, for a few frames.
for s in $("$corrode" list | awk '{print $1}'); do
    n=$(grep -c '"name"' "$assets/scenes/$s.json")
    sets=()
    for ((i = 0; i < n; i++)); do sets+=(--set "solids[$i].resolution=24"); done
    grep -q '"fluid"' "$assets/scenes/$s.json" && sets+=(--set fluid.resolution=24)
    expect 0 "wrote 3 frames of scene '$s'" -- run --scene "$s" "${sets[@]}" --render-every 0 --no-progress --frames 3 --out "$tmp/s_$s"
    lines=$(wc -l < "$tmp/s_$s/stats.jsonl")
    [[ $lines -eq 3 ]] || { echo "FAIL: $s: $lines stats lines, want 3"; fail=1; }
done

# Malformed files: exit 2, the file, the JSON path, what was found and what was expected.
scene unknown '{ "shape": { "type": "sphere", "radius": 0.3 }, "resoluton": 24 }'
expect 2 "unknown.json: solids[0].resoluton: unknown key; did you mean 'resolution'?" -- run --scene "$tmp/unknown.json" $q
scene type '{ "shape": { "type": "sphere", "radius": "big" } }'
expect 2 'type.json: solids[0].shape.radius: expected a number in (0, 1000] (m), found the string "big"' -- run --scene "$tmp/type.json" $q
scene nanfile '{ "shape": { "type": "sphere", "radius": NaN } }'
expect 2 "nanfile.json: not valid JSON: parse error at line 4" -- run --scene "$tmp/nanfile.json" $q
scene ok "$ball"
expect 2 "solids[0].material.B: expected a finite number in [0, 1e5] (K), found nan (after --set solids[0].material.B=nan)" -- run --scene "$tmp/ok.json" --set solids[0].material.B=nan $q
scene negres '{ "shape": { "type": "sphere", "radius": 0.3 }, "resolution": -8 }'
expect 2 "negres.json: solids[0].resolution: expected an integer in [12, 512], found -8" -- run --scene "$tmp/negres.json" $q
scene big '{ "name": "a", "shape": { "type": "sphere" }, "resolution": 512 }, { "name": "b", "shape": { "type": "sphere" }, "resolution": 512 }'
expect 2 "over the limit of 4.00 GiB" -- run --scene "$tmp/big.json" $q
expect 2 "over the limit of 2.0 MiB" -- run --scene "$tmp/ok.json" --set solids[0].resolution=64 --max-grid-memory 0.002 $q
scene noobj '{ "mesh": "missing.obj" }'
expect 2 "noobj.json: solids[0].mesh: " -- run --scene "$tmp/noobj.json" $q
expect 2 "missing.obj" -- run --scene "$tmp/noobj.json" $q
scene openobj "{ \"mesh\": \"$assets/meshes/open_cube.obj\" }"
expect 2 "boundary edge" -- run --scene "$tmp/openobj.json" $q
expect 2 "--set solids[3].resolution=32: solids has 1 element" -- run --scene "$tmp/ok.json" --set solids[3].resolution=32 $q
expect 2 "is not a key path" -- run --scene "$tmp/ok.json" --set 'solids[x]=1' $q
expect 2 "solids[0].resolutoin: unknown key; did you mean 'resolution'?" -- run --scene "$tmp/ok.json" --set solids[0].resolutoin=32 $q
expect 2 "--probe phi:0,0:1,1,1:4: expected FIELD:x0,y0,z0:x1,y1,z1:N" -- run --scene "$tmp/ok.json" --probe phi:0,0:1,1,1:4 $q
expect 2 "unknown field 'vorticity'" -- run --scene "$tmp/ok.json" --probe vorticity:0,0,0:1,1,1:4 $q
expect 2 "--replay $tmp/none.replay: no such readable file" -- run --scene "$tmp/ok.json" --replay "$tmp/none.replay" $q
scene target '{ "name": "target", "shape": { "type": "sphere", "radius": 0.3 }, "resolution": 24, "position": [0, 2, 0] }'
printf 'corrode-replay 1\n0.0 2 2 0 -1 0 0 10 0.03 0.05\n' > "$tmp/hit.replay"
printf 'corrode-replay 1\n0.0 2 0 zero\n' > "$tmp/bad.replay"
expect 2 "bad.replay" -- run --scene "$tmp/ok.json" --replay "$tmp/bad.replay" $q
expect 0 "1 acid shot to fire (scene and --replay)" -- run --scene "$tmp/target.json" --replay "$tmp/hit.replay" \
    --render-every 0 --no-progress --frames 10 --out "$tmp/replayed"
grep -q '"projectile_hits":1' "$tmp/replayed/stats.jsonl" || { echo "FAIL: the replayed shot did not hit"; fail=1; }
tail -1 "$tmp/replayed/stats.jsonl" | grep -q '"acid":0.0,' && { echo "FAIL: no acid after the hit"; fail=1; }
expect 2 "does not exist" -- run --scene "$tmp/absent.json" $q
expect 2 "unknown scene 'atlantis'" -- run --scene atlantis $q
expect 2 "--mesh-format expects ply or obj" -- run --scene "$tmp/ok.json" --mesh-format stl $q
echo "garbage" > "$tmp/bad.ckpt"
expect 2 "bad.ckpt: not a Corrode checkpoint (bad magic header)" -- run --resume "$tmp/bad.ckpt" $q
expect 2 "--resume takes the scene from the checkpoint" -- run --resume "$tmp/bad.ckpt" --scene showcase $q
# An interrupted or failed load writes nothing.
[[ -e "$tmp/o" ]] && { echo "FAIL: a rejected run created its output folder"; fail=1; }

# Outputs: stats, meshes (PLY and OBJ), VDB, probes, PNG frames, scene.json.
out="$tmp/full"
expect 0 "wrote 4 frames" -- run --scene "$tmp/ok.json" --frames 4 --out "$out" --no-progress --render-every 2 --size 160x90 \
    --mesh-every 2 --vdb-every 3 --probe phi:-1,0,0:1,0,0:11 --probe density:0,0,0:0,0,0:1 --probe-every 2
for f in stats.jsonl scene.json frame_00000.png frame_00002.png meshes/frame_00000_ball.ply meshes/frame_00002_ball.ply \
         vdb/frame_00000.vdb vdb/frame_00003.vdb probe_0.csv probe_1.csv; do
    [[ -s "$out/$f" ]] || { echo "FAIL: missing $out/$f"; fail=1; }
done
[[ $(wc -l < "$out/stats.jsonl") -eq 4 ]] || { echo "FAIL: stats lines"; fail=1; }
[[ $(wc -l < "$out/probe_0.csv") -eq 23 ]] || { echo "FAIL: probe_0.csv has $(wc -l < "$out/probe_0.csv") lines, want 1 + 2 x 11"; fail=1; }
head -1 "$out/probe_0.csv" | grep -q '^frame,time,sample,x,y,z,body,phi$' || { echo "FAIL: probe header"; fail=1; }
find "$out" -name '*.tmp' | grep -q . && { echo "FAIL: temporary files left"; fail=1; }
expect 0 "2 mesh files" -- run --scene "$tmp/ok.json" --frames 2 --out "$tmp/objs" --no-progress --render-every 0 --mesh-every 1 --mesh-format obj
[[ -s "$tmp/objs/meshes/frame_00001_ball.obj" ]] || { echo "FAIL: OBJ mesh"; fail=1; }
# video.mp4: corrode hands the PNG frames to ffmpeg when it is on PATH (a stand-in here that
# checks the arguments and writes the file; the real encoder is not needed for the test).
mkdir -p "$tmp/bin"
cat > "$tmp/bin/ffmpeg" <<'SH'
#!/bin/sh
for a; do last=$a; done
case " $* " in *" -pattern_type glob "*"frame_*.png"*" -f mp4 "*) ;; *) echo "unexpected ffmpeg arguments: $*" >&2; exit 3;; esac
echo "not really an mp4" > "$last"
SH
chmod +x "$tmp/bin/ffmpeg"
PATH="$tmp/bin:$PATH" expect 0 "2 images + video.mp4" -- run --scene "$tmp/ok.json" --frames 2 --size 64x36 --no-progress --out "$tmp/video"
[[ -s "$tmp/video/video.mp4" && ! -e "$tmp/video/video.mp4.tmp" ]] || { echo "FAIL: video.mp4"; fail=1; }
# The real encoder (scripts/install-deps.sh installs ffmpeg): a playable MP4 of the 2 frames.
if command -v ffmpeg >/dev/null && command -v ffprobe >/dev/null; then
    expect 0 "2 images + video.mp4" -- run --scene "$tmp/ok.json" --frames 2 --size 64x36 --no-progress --out "$tmp/realvideo"
    frames=$(ffprobe -v error -select_streams v:0 -count_frames -show_entries stream=nb_read_frames,width,height -of csv=p=0 "$tmp/realvideo/video.mp4" 2>&1)
    [[ "$frames" == "64,36,2" ]] || { echo "FAIL: video.mp4 by ffmpeg: ffprobe says '$frames', want 64,36,2"; fail=1; }
else
    echo "note: no ffmpeg on PATH, the real encoding is not checked"
fi
exit $fail
