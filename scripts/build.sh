#!/usr/bin/env bash
# Configures and builds viewaug. Usage: scripts/build.sh [BUILD_DIR] [extra cmake args...]
# Environment: BUILD_TYPE (default RelWithDebInfo), JOBS (default: all cores).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
shift || true
jobs=${JOBS:-$(nproc)}
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-RelWithDebInfo}" "$@" >/dev/null
cmake --build "$build" -j"$jobs"
