#!/usr/bin/env bash
# Drives the Scene panel's grid-resolution slider of the real `corrode play` under Xvfb with
# xdotool: pauses the wall preset, drags the slider to a coarse grid, then to a fine one. After
# each release the scene must be rebuilt at the new resolution without the program dying, and
# the picture must show the new surface: the coarse wall (a rounded slab: the 7 cm wall is about
# one cell thick there) and the fine one (sharp edges) differ over thousands of pixels of the 3D
# view. A renderer that kept the previous world's GPU mesh (body ids and mesh versions start
# again in a rebuilt world, and a paused world does not re-mesh) showed the coarse wall again.
#
# The clicks go to fixed window positions of the default ImGui layout at 1280x720: the Scene
# panel at the top left, one row (17 px) per preset, then the 150 px slider spanning 16-256
# cells from x = 18 to 168, then the Pause button. Exit 77 (skipped) without xdotool.
set -eu
corrode=$1
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: run scripts/install-deps.sh"; exit 1; }
command -v xdotool >/dev/null || { echo "xdotool missing: skipped"; exit 77; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
presets=$("$corrode" list | wc -l)
slider_y=$((43 + 17 * presets + 24))
pause_y=$((slider_y + 44))
cells_x() { echo $((18 + ($1 - 16) * 150 / 240)); }  # slider position of a resolution
cat > "$out/session.sh" <<SH
set -u
"$corrode" play --scene wall --size 1280x720 > "$out/play.log" 2>&1 &
pid=\$!
shot() {  # screenshot of the 3D view (right of the panels, left of the stats)
    import -window root "$out/full.png" 2>/dev/null && convert "$out/full.png" -crop 500x440+390+190 +repage "$out/\$1.png"
}
alive() { kill -0 \$pid 2>/dev/null || { echo "corrode play died (\$1)"; cat "$out/play.log"; exit 1; }; }
for i in \$(seq 1 60); do   # up to 30 s for the first frame (llvmpipe JIT on a busy machine)
    sleep 0.5
    shot start || continue
    [ "\$(identify -format %k "$out/start.png")" -gt 100 ] && break
done
alive "at start"
xdotool mousemove 65 $pause_y click 1   # Pause: the rebuilt worlds never step or re-mesh
sleep 1
drag() {  # press on the slider at x = \$1 and release: one rebuild
    xdotool mousemove \$1 $slider_y
    sleep 0.3; xdotool mousedown 1; sleep 0.5; xdotool mouseup 1
}
drag $(cells_x 24)
for i in \$(seq 1 60); do   # the coarse wall: differs from the 96-cell start
    sleep 0.5; alive "rebuilding at 24 cells"
    shot coarse || continue
    [ "\$(compare -metric AE -fuzz 5% "$out/start.png" "$out/coarse.png" null: 2>&1)" -gt 5000 ] 2>/dev/null && break
done
sleep 2; shot coarse
drag $(cells_x 200)
for i in \$(seq 1 60); do   # the fine wall: differs from the coarse one
    sleep 0.5; alive "rebuilding at 200 cells"
    shot fine || continue
    [ "\$(compare -metric AE -fuzz 5% "$out/coarse.png" "$out/fine.png" null: 2>&1)" -gt 5000 ] 2>/dev/null && break
done
sleep 1; alive "after the rebuilds"
# A crash before the end, or one on the way out, fails the test: the program must still be
# running here, and end by the signal (143) or cleanly (0), not by another one.
kill -0 \$pid 2>/dev/null || { echo "corrode play died before the end"; cat "$out/play.log" 2>/dev/null; exit 1; }
kill \$pid; wait \$pid; rc=\$?
[ \$rc -eq 143 ] || [ \$rc -eq 0 ] || { echo "corrode play ended with status \$rc"; exit 1; }
exit 0
SH
xvfb-run -a -s "-screen 0 1280x720x24" bash "$out/session.sh" 2>&1
for f in start coarse fine; do
    [[ -s "$out/$f.png" ]] || { echo "missing $f.png"; exit 1; }
done
d1=$(compare -metric AE -fuzz 5% "$out/start.png" "$out/coarse.png" null: 2>&1 || true)
d2=$(compare -metric AE -fuzz 5% "$out/coarse.png" "$out/fine.png" null: 2>&1 || true)
echo "pixels changed: 96 -> 24 cells $d1, 24 -> 200 cells $d2 (of 220000)"
[[ $d1 -gt 5000 ]] || { echo "the coarse rebuild did not change the picture"; exit 1; }
[[ $d2 -gt 5000 ]] || { echo "the fine rebuild did not change the picture (stale mesh?)"; exit 1; }
exit 0
