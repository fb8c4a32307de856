#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test through ctest.
# Usage: scripts/test.sh [--sanitize] [ctest args...]
#   --sanitize   build in build-asan with -fsanitize=address,undefined and run the suite there
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
sanitize=0
if [[ ${1:-} == --sanitize ]]; then sanitize=1; shift; fi
"$root/scripts/setup.sh"
if ((sanitize)); then
  build=$root/build-asan
  BUILD_TYPE=Debug "$root/scripts/build.sh" "$build" -DVIEWAUG_SANITIZE=ON -DVIEWAUG_BUILD_BENCHMARKS=OFF
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=0
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
else
  build=$root/build
  "$root/scripts/build.sh" "$build"
fi
cd "$build"
ctest --output-on-failure -j"$(nproc)" "$@"
