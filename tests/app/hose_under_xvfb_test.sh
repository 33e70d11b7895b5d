#!/usr/bin/env bash
# The liquid switched on live in the real `corrode play` under Xvfb, driven with xdotool: a scene
# with one stone block and no fluid section (tests/app/scenes/dry_block.json) runs; F switches the
# liquid on (an empty tank around the block), H picks the hose, holding the left button over the
# block pours water on it, F switches the liquid off again. Nothing else moves in the scene, so
# the picture must change where the water is (thousands of pixels) and go back when the liquid is
# switched off (the water is no longer drawn); the program must live through all of it and quit
# with status 0. Exit 77 (skipped) without xdotool.
#   hose_under_xvfb_test.sh CORRODE SCENE
set -eu
corrode=$1
scene=$2
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: run scripts/install-deps.sh"; exit 1; }
command -v xdotool >/dev/null || { echo "xdotool missing: skipped"; exit 77; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cat > "$out/session.sh" <<SH
set -u
cd "$out"   # a fresh working directory: no imgui.ini from an earlier run moves the panels
"$corrode" play --scene "$scene" --size 1280x720 > "$out/play.log" 2>&1 &
pid=\$!
shot() {  # the 3D view between the panels
    import -window root "$out/full.png" 2>/dev/null && convert "$out/full.png" -crop 460x420+400+200 +repage "$out/\$1.png"
}
alive() { kill -0 \$pid 2>/dev/null || { echo "corrode play died (\$1)"; cat "$out/play.log"; exit 1; }; }
for i in \$(seq 1 60); do   # up to 30 s for the first frame
    sleep 0.5
    shot start || continue
    [ "\$(identify -format %k "$out/start.png")" -gt 100 ] && break
done
alive "at start"
xdotool mousemove 640 300
sleep 0.3; xdotool key f; sleep 1; alive "liquid on"
xdotool key h; sleep 0.5
xdotool mousedown 1; sleep 4; xdotool mouseup 1   # pour for 4 s of real time
sleep 1; alive "after pouring"; shot poured
xdotool key f
poured=\$(compare -metric AE -fuzz 8% "$out/start.png" "$out/poured.png" null: 2>&1 || true)
for i in \$(seq 1 30); do   # a slow frame may still show the water: wait for one without it
    sleep 0.5; alive "liquid off"
    shot off || continue
    left=\$(compare -metric AE -fuzz 8% "$out/start.png" "$out/off.png" null: 2>&1 || true)
    [ "\${left%.*}" -lt \$(( \${poured%.*} / 3 )) ] 2>/dev/null && break
done
xdotool key Escape
for i in \$(seq 1 20); do kill -0 \$pid 2>/dev/null || break; sleep 0.5; done
wait \$pid; rc=\$?
[ \$rc -eq 0 ] || { echo "corrode play exited with \$rc"; cat "$out/play.log"; exit 1; }
exit 0
SH
xvfb-run -a -s "-screen 0 1280x720x24" bash "$out/session.sh" 2>&1
for f in start poured off; do [[ -s "$out/$f.png" ]] || { echo "missing $f.png"; exit 1; }; done
poured=$(compare -metric AE -fuzz 8% "$out/start.png" "$out/poured.png" null: 2>&1 || true)
left=$(compare -metric AE -fuzz 8% "$out/start.png" "$out/off.png" null: 2>&1 || true)
echo "pixels changed: by the pour $poured, left once the liquid is off $left (of 193200)"
[[ ${poured%.*} -gt 2000 ]] || { echo "the pour did not show"; cat "$out/play.log"; exit 1; }
[[ ${left%.*} -lt $(( ${poured%.*} / 3 )) ]] || { echo "the water stayed after switching the liquid off"; exit 1; }
grep -q "liquid on" "$out/play.log" && grep -q "liquid off" "$out/play.log" || { echo "no switch in the log"; exit 1; }
exit 0
