#!/usr/bin/env bash
# Regenerates docs/screenshot.png, the README's picture: `corrode play` under Xvfb with its panels.
#   scripts/screenshot.sh [SCENE] [FRAMES]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
scene=${1:-showcase}
frames=${2:-90}
cmake --build "$root/build" -j"$(nproc)" --target corrode >/dev/null
xvfb-run -a -s "-screen 0 1280x720x24" \
  "$root/build/corrode" play --scene "$scene" --frames "$frames" --size 1280x720 \
  --screenshot "$root/docs/screenshot.png"
