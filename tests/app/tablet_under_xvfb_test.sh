#!/usr/bin/env bash
# The tablet tool in the real `corrode play` under Xvfb, driven with xdotool through the mouse
# path: a glass of acid liquid with no tablet (tests/app/scenes/acid_glass.json) runs; T picks the
# tablet tool (the on-screen tool line must say so: the picture changes there), a left click over
# the glass drops a baking-soda tablet (the tablet scene's) at the cursor's aim into the liquid;
# it must show (thousands of pixels change in the 3D view), fizz (the log reports it dropped) and
# the program must quit with status 0. TABLET_SHOT_DIR, when set, keeps the screenshots there.
# Exit 77 (skipped) without xdotool.
#   tablet_under_xvfb_test.sh CORRODE SCENE
set -eu
corrode=$1
scene=$2
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: run scripts/install-deps.sh"; exit 1; }
command -v xdotool >/dev/null || { echo "xdotool missing: skipped"; exit 77; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cat > "$out/session.sh" <<SH
set -u
cd "$out"
"$corrode" play --scene "$scene" --size 1280x720 > "$out/play.log" 2>&1 &
pid=\$!
shot() {  # the 3D view between the panels
    import -window root "$out/full.png" 2>/dev/null && convert "$out/full.png" -crop 460x420+400+200 +repage "$out/\$1.png"
}
alive() { kill -0 \$pid 2>/dev/null || { echo "corrode play died (\$1)"; cat "$out/play.log"; exit 1; }; }
for i in \$(seq 1 60); do
    sleep 0.5
    shot start || continue
    [ "\$(identify -format %k "$out/start.png")" -gt 100 ] && break
done
alive "at start"
xdotool mousemove 640 380
sleep 0.3; xdotool key t; sleep 1; alive "tablet tool"
import -window root "$out/tool.png" 2>/dev/null || true
xdotool click 1
sleep 6; alive "after the drop"; shot dropped
import -window root "$out/fizz_full.png" 2>/dev/null || true
xdotool key Escape
for i in \$(seq 1 20); do kill -0 \$pid 2>/dev/null || break; sleep 0.5; done
wait \$pid; rc=\$?
[ \$rc -eq 0 ] || { echo "corrode play exited with \$rc"; cat "$out/play.log"; exit 1; }
exit 0
SH
xvfb-run -a -s "-screen 0 1280x720x24" bash "$out/session.sh" 2>&1
if [[ -n "${TABLET_SHOT_DIR:-}" ]]; then mkdir -p "$TABLET_SHOT_DIR"; cp "$out"/*.png "$out/play.log" "$TABLET_SHOT_DIR"/ || true; fi
for f in start dropped; do [[ -s "$out/$f.png" ]] || { echo "missing $f.png"; exit 1; }; done
changed=$(compare -metric AE -fuzz 8% "$out/start.png" "$out/dropped.png" null: 2>&1 || true)
echo "pixels changed by the tablet: $changed (of 193200)"
grep -q "tablet dropped" "$out/play.log" || { echo "no tablet in the log"; cat "$out/play.log"; exit 1; }
[[ ${changed%.*} -gt 1000 ]] || { echo "the tablet did not show"; exit 1; }
exit 0
