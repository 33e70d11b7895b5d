#!/usr/bin/env bash
# `corrode play` steps a scene as `corrode run` does (issue 22): steps of the length the scene's
# time_step and fps give (here 4 ms: 50 fps, 5 steps a frame), not a fixed 1/60 s of its own.
# Both the window (under Xvfb) and the headless fallback.
set -eu
corrode=$1
scene=$2
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: run scripts/install-deps.sh"; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
log=$(xvfb-run -a -s "-screen 0 640x360x24" "$corrode" play --scene "$scene" --frames 40 --size 640x360 2>&1)
echo "$log"
line=$(grep "corrode play: 40 frames" <<<"$log") || { echo "no summary line from play"; exit 1; }
dt=$(sed -n 's/.* steps of \([^ ]*\) s.*/\1/p' <<<"$line")
echo "play (window): steps of $dt s (expected 0.004)"
[[ "$dt" == "0.004" ]] || { echo "play steps $dt s, not the scene's 0.004 s"; exit 1; }
# The headless fallback runs the scene through `corrode run`'s loop: 3 frames of 5 steps.
env -u DISPLAY -u WAYLAND_DISPLAY "$corrode" play --scene "$scene" --frames 3 --size 160x90 \
    --out "$out/frames" > "$out/headless.log" 2>&1
"$corrode" run --scene "$scene" --frames 3 --render-every 0 --out "$out/run" --no-progress > /dev/null
strip='del(.timings_ms)'
diff <(jq -c "$strip" "$out/frames/stats.jsonl") <(jq -c "$strip" "$out/run/stats.jsonl") ||
    { echo "play's headless fallback and run step the scene differently"; exit 1; }
echo "headless play and run: the same stats"
exit 0
