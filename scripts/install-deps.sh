#!/usr/bin/env bash
# Installs the Debian 12 packages Corrode needs, and nothing when they are all present.
# Uses sudo when not root. Safe to run repeatedly.
set -euo pipefail

PACKAGES=(
  cmake g++ make pkg-config git
  libgtest-dev libbenchmark-dev
  libglfw3-dev libglm-dev libimgui-dev libstb-dev python3-glad
  libegl-dev libgl-dev libopengl-dev libgl1-mesa-dri libegl-mesa0
  libopenvdb-dev libtbb-dev libboost-iostreams-dev libblosc-dev nlohmann-json3-dev
  libeigen3-dev libcli11-dev
  libmeshoptimizer-dev
  xvfb xauth imagemagick xdotool
  ffmpeg
  clang-14 libclang-rt-14-dev   # the sanitizer suite and the libFuzzer harnesses (its runtime is only a Recommends)
)

missing=()
for p in "${PACKAGES[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null || true)
  [[ "$status" == "install ok installed" ]] || missing+=("$p")
done

if [[ ${#missing[@]} -eq 0 ]]; then
  echo "[corrode] all ${#PACKAGES[@]} Debian packages present"
  exit 0
fi

SUDO=""
if [[ $(id -u) -ne 0 ]]; then
  command -v sudo >/dev/null || { echo "[corrode] need root or sudo to install: ${missing[*]}" >&2; exit 1; }
  SUDO="sudo"
fi
echo "[corrode] installing: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
