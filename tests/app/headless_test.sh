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
for f in 0 1 2; do
    png="$out/frames/frame_0000$f.png"
    [[ -s "$png" ]] || { echo "missing $png"; exit 1; }
done
# Not a blank picture: the torus and the ground give many colours.
colours=$(identify -format %k "$out/frames/frame_00002.png")
echo "unique colours: $colours"
[[ $colours -gt 50 ]]
ls "$out/frames" | grep -q '\.tmp$' && { echo "temporary file left behind"; exit 1; }
exit 0
