#!/usr/bin/env bash
# `corrode play` with no display renders PNG frames and says where they are.
set -eu
corrode=$1
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
log=$(env -u DISPLAY -u WAYLAND_DISPLAY "$corrode" play --frames 3 --size 320x180 --out "$out/frames" 2>&1)
echo "$log"
grep -q "no display found" <<<"$log"
grep -q "wrote 3 frames" <<<"$log"
grep -q "$out/frames" <<<"$log"
# The closing lines say what was rendered, where, and how to play it in a window.
grep -q "rendered 3 frames of the scene 'corner'" <<<"$log"
grep -q "pictures are $out/frames/frame_00000.png" <<<"$log"
grep -q "corrode play --scene corner" <<<"$log"
for f in 0 1 2; do
    png="$out/frames/frame_0000$f.png"
    [[ -s "$png" ]] || { echo "missing $png"; exit 1; }
done
# Not a blank picture: the default scene's block and the ground give many colours.
colours=$(identify -format %k "$out/frames/frame_00002.png")
echo "unique colours: $colours"
[[ $colours -gt 50 ]]
ls "$out/frames" | grep -q '\.tmp$' && { echo "temporary file left behind"; exit 1; }
exit 0
