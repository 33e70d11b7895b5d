#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to the demo: installs what is missing, builds, and
# runs `corrode play` (a window when there is a display; PNG frames rendered headlessly when
# there is none). Extra arguments go to `corrode play`.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/install-deps.sh"
cmake -S "$root" -B "$root/build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$root/build" -j"$(nproc)" --target corrode
exec "$root/build/corrode" play "$@"
