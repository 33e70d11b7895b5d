#!/usr/bin/env bash
# Runs the real `corrode play` under Xvfb: once for a few frames with the app's own screenshot
# (glReadPixels of the back buffer), once left running while the X server is screenshot
# (ImageMagick import). Neither picture may be empty.
set -eu
corrode=$1
command -v xvfb-run >/dev/null || { echo "xvfb-run missing: run scripts/install-deps.sh"; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cat > "$out/session.sh" <<SH
set -u
"$corrode" play --frames 40 --size 1280x720 --screenshot "$out/app.png" || exit 1
"$corrode" play --size 1280x720 > "$out/play.log" 2>&1 &
pid=\$!
for i in \$(seq 1 40); do   # up to 20 s for the first frame (llvmpipe JIT on a busy machine)
    sleep 0.5
    import -window root "$out/x.png" 2>/dev/null || continue
    [ "\$(identify -format %k "$out/x.png")" -gt 100 ] && break
done
# A crash before the end, or one on the way out, fails the test: the program must still be
# running here, and end by the signal (143) or cleanly (0), not by another one.
kill -0 \$pid 2>/dev/null || { echo "corrode play died before the end"; cat "$out/play.log" 2>/dev/null; exit 1; }
kill \$pid; wait \$pid; rc=\$?
[ \$rc -eq 143 ] || [ \$rc -eq 0 ] || { echo "corrode play ended with status \$rc"; exit 1; }
exit 0
SH
xvfb-run -a -s "-screen 0 1280x720x24" bash "$out/session.sh" 2>&1
for f in app x; do
    [[ -s "$out/$f.png" ]] || { echo "missing $f.png"; exit 1; }
    colours=$(identify -format %k "$out/$f.png")
    size=$(identify -format %wx%h "$out/$f.png")
    echo "$f.png: $size, $colours unique colours"
    [[ $colours -gt 100 ]] || { echo "$f.png looks empty"; exit 1; }
done
[[ $(identify -format %wx%h "$out/app.png") == 1280x720 ]]
exit 0
