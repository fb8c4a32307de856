#!/usr/bin/env bash
# Configures and builds viewaug. Usage: scripts/build.sh [BUILD_DIR] [extra cmake args...]
# Environment: BUILD_TYPE (default RelWithDebInfo), JOBS (default: all cores), VIEWAUG_PCH=1
# (precompiled headers instead of ccache: for cold builds, as in CI).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
shift || true
jobs=${JOBS:-$(nproc)}
pch=OFF
if [[ ${VIEWAUG_PCH:-0} == 1 ]]; then pch=ON; fi
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-RelWithDebInfo}" -DVIEWAUG_PCH=$pch "$@" >/dev/null
cmake --build "$build" -j"$jobs"
