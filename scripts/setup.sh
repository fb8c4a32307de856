#!/usr/bin/env bash
# Installs the Debian 12 packages viewaug needs, only those that are missing (fast when all
# are present). Run as root or with sudo available.
set -euo pipefail

# Build tools and libraries.
PKGS=(build-essential cmake pkg-config ccache
      libopencv-dev libembree-dev libopenexr-dev libtbb-dev nlohmann-json3-dev libassimp-dev
      libeigen3-dev libcli11-dev libpugixml-dev libzip-dev zipcmp zipmerge ziptool libmatio-dev zlib1g-dev
      libgtest-dev libgmock-dev libbenchmark-dev libdlib-dev)
# Data: CAD models, light probes, natural photos for negatives/backgrounds/whitening statistics.
PKGS+=(sweethome3d-furniture blender-data opencv-doc)
# Extra packages a caller asks for (e.g. scripts/test.sh asks for chromium when it is needed).
PKGS+=("$@")

missing=()
for p in "${PKGS[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if ((${#missing[@]} == 0)); then
  echo "[setup] all ${#PKGS[@]} packages present"
  exit 0
fi
echo "[setup] installing ${#missing[@]} missing packages: ${missing[*]}"
SUDO=""
if [[ $(id -u) -ne 0 ]]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
