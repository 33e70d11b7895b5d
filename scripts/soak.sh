#!/usr/bin/env bash
# Soak (issue 28): runs `corrode run` on the wall and the pillars for N frames with a seeded
# stream of random acid shots (a replay), and checks every frame of stats.jsonl:
#   - no non-finite value (no null, the run exits 0);
#   - every ledger closed: acid fired + poured = in flight + deposited + missed + spilled;
#     solid mass + dissolved + geometry removed = the initial mass; mass debt = metal removed -
#     geometry removed (relative 1e-6 of the ledger's scale);
#   - no body's centre of mass below the ground;
#   - resident memory flat from frame W to the end (at most +5 % + 16 MiB), sampled from /proc.
#
#   scripts/soak.sh [--frames N (3000)] [--resolution R (scene's)] [--window W (300)] [--seed S (1)]
#                   [--corrode PATH (build/corrode)] [--scenes "wall pillars"] [--out DIR (temporary)]
#
# The ctest `soak.short` runs a short version (label soak_short: coarse grids, 240 frames).
set -u
root=$(cd "$(dirname "$0")/.." && pwd)
frames=3000 res="" window=300 seed=1 corrode=$root/build/corrode scenes="wall pillars" out=""
while [[ $# -gt 0 ]]; do
    case $1 in
        --frames) frames=$2; shift 2 ;;
        --resolution) res=$2; shift 2 ;;
        --window) window=$2; shift 2 ;;
        --seed) seed=$2; shift 2 ;;
        --corrode) corrode=$2; shift 2 ;;
        --scenes) scenes=$2; shift 2 ;;
        --out) out=$2; shift 2 ;;
        *) echo "soak.sh: unknown argument $1"; exit 2 ;;
    esac
done
if [[ -z $out ]]; then out=$(mktemp -d); trap 'rm -rf "$out"' EXIT; fi
mkdir -p "$out"
status=0
for scene in $scenes; do
    json=$root/assets/scenes/$scene.json
    [[ -f $json ]] || { echo "soak.sh: no scene $json"; exit 2; }
    # The shots: seeded, aimed from a ring around the camera's target at points near it, about
    # two shots for every three frames.
    python3 - "$json" "$frames" "$seed" "$out/$scene.replay" <<'PY'
import json, math, random, sys
scene = json.load(open(sys.argv[1]))
frames, seed = int(sys.argv[2]), int(sys.argv[3])
fps = float(scene.get("fps", 30.0))
target = scene.get("camera", {}).get("target", [0.0, 0.5, 0.0])
rng = random.Random(seed)
n = max(1, frames * 2 // 3)
times = sorted(rng.uniform(0.0, frames / fps) for _ in range(n))
with open(sys.argv[4], "w") as f:
    f.write("corrode-replay 1\n")
    for t in times:
        a = rng.uniform(0.0, 2.0 * math.pi)
        o = [target[0] + 2.5 * math.cos(a), target[1] + rng.uniform(0.0, 1.5), target[2] + 2.5 * math.sin(a)]
        aim = [target[i] + rng.uniform(-0.4, 0.4) for i in range(3)]
        d = [aim[i] - o[i] for i in range(3)]
        l = math.sqrt(sum(x * x for x in d))
        f.write("%.6f %.6f %.6f %.6f %.6f %.6f %.6f %.3f %.3f %.3f\n" % (
            t, *o, *(x / l for x in d), rng.uniform(6.0, 20.0), rng.uniform(0.02, 0.06), rng.uniform(0.01, 2.0)))
PY
    sets=()
    if [[ -n $res ]]; then
        n=$(python3 -c "import json,sys; print(len(json.load(open(sys.argv[1]))['solids']))" "$json")
        for ((i = 0; i < n; i++)); do sets+=(--set "solids[$i].resolution=$res"); done
    fi
    dir=$out/$scene
    rm -rf "$dir"
    "$corrode" run --scene "$scene" "${sets[@]}" --replay "$out/$scene.replay" --frames "$frames" --render-every 0 \
        --no-progress --out "$dir" > "$out/$scene.log" 2>&1 &
    pid=$!
    : > "$out/$scene.rss"
    while kill -0 "$pid" 2> /dev/null; do  # frame (lines written so far) and resident KiB
        rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2> /dev/null)
        lines=$( (wc -l < "$dir/stats.jsonl") 2> /dev/null || echo 0)
        [[ -n $rss ]] && echo "$lines $rss" >> "$out/$scene.rss"
        sleep 0.2
    done
    wait "$pid"
    rc=$?
    if [[ $rc -ne 0 ]]; then
        echo "soak.sh: FAIL: $scene: corrode run exited $rc:"; tail -3 "$out/$scene.log"; status=1; continue
    fi
    python3 - "$dir/stats.jsonl" "$dir/scene.json" "$out/$scene.rss" "$frames" "$window" "$scene" <<'PY' || status=1
import json, sys
stats, scene_json, rss_file, frames, window, name = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
scene = json.load(open(scene_json))
ground = scene.get("ground", {})
ground_on, ground_h = ground.get("enabled", True), float(ground.get("height", 0.0))
bad = []
lines = open(stats).read().splitlines()
if len(lines) != frames: bad.append("%d stats lines, want %d" % (len(lines), frames))
initial = None
worst = {"acid": 0.0, "mass": 0.0, "debt": 0.0}
shots_hit = 0
below = set()
for n, line in enumerate(lines):
    if "null" in line: bad.append("frame %d: a null (non-finite value)" % n); break
    j = json.loads(line)
    t = j["totals"]
    acid_in = t["acid_fired"] + t["acid_poured"]
    acid_out = t["acid_in_flight"] + t["acid_deposited"] + t["acid_missed"] + t["acid_spilled"]
    mass = t["solid_mass"] + t["dissolved_mass"] + t["geometry_removed"]
    if initial is None: initial = mass
    worst["acid"] = max(worst["acid"], abs(acid_in - acid_out) / max(1.0, acid_in))
    worst["mass"] = max(worst["mass"], abs(mass - initial) / initial)
    worst["debt"] = max(worst["debt"], abs(t["mass_debt"] - (t["metal_removed"] - t["geometry_removed"])) / max(1e-9, initial))
    shots_hit += j["flags"]["projectile_hits"]
    if ground_on:
        for b in j["bodies"]:
            if b["dynamic"] and b["com"][1] < ground_h - 1e-3 and b["name"] not in below:
                below.add(b["name"])
                bad.append("frame %d: body %s (%.3g m^3) has its centre of mass at y = %g, below the ground (%g)" % (
                    n, b["name"], b["volume"], b["com"][1], ground_h))
for k, v in worst.items():
    if v > 1e-6: bad.append("the %s ledger is open by %.3g (relative)" % (k, v))
samples = [tuple(map(int, l.split())) for l in open(rss_file) if len(l.split()) == 2]
after = [kib for frame, kib in samples if frame >= window]
grew = None
if len(after) >= 2 and frames > window:
    grew = after[-1] - after[0]
    if after[-1] > after[0] * 1.05 + 16 * 1024:
        bad.append("resident memory grew from %.1f MiB (frame %d) to %.1f MiB at the end" % (after[0] / 1024, window, after[-1] / 1024))
print("soak.sh: %s: %d frames, %d shot hits; ledgers open by acid %.2g, mass %.2g, debt %.2g; RSS %s" % (
    name, len(lines), shots_hit, worst["acid"], worst["mass"], worst["debt"],
    "from %.1f to %.1f MiB after frame %d" % (after[0] / 1024, after[-1] / 1024, window) if grew is not None else "not sampled after frame %d" % window))
for b in bad: print("soak.sh: FAIL: %s: %s" % (name, b))
sys.exit(1 if bad else 0)
PY
done
exit $status
