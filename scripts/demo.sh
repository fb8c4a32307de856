#!/usr/bin/env bash
# The Quick start's first command: installs what is missing (apt-get), builds in Release and
# runs `viewaug demo` (the embedded default) into demo-out/.
# Usage: scripts/demo.sh [viewaug demo options, e.g. --out DIR --threads 2]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/scripts/setup.sh"
build=$root/build-release
echo "[demo] building in $build (Release)"
BUILD_TYPE=Release "$root/scripts/build.sh" "$build" -DVIEWAUG_BUILD_TESTS=OFF
cd "$root"
if [[ " $* " != *" --out "* ]]; then set -- --out "$root/demo-out" "$@"; fi
exec "$build/apps/viewaug/viewaug" demo "$@"
