#!/usr/bin/env bash
# libFuzzer targets of the parsers (fuzz/): builds them with clang, ASan and UBSan in build-fuzz
# and runs each for SECONDS, starting from the seed corpus fuzz/corpus/<target>/.
# Usage:
#   scripts/fuzz.sh install            installs clang + libclang-rt-14-dev (not needed by the normal build)
#   scripts/fuzz.sh SECONDS [TARGET..] builds, then runs every target (or the named ones: manifest voc rle
#                                      pascal3d obj off sh3f exr dpm_model comp3) for SECONDS each
# Environment: JOBS (build jobs, default 2), FUZZ_BUILD (default ROOT/build-fuzz).
# The working corpus (seeds + what the fuzzer adds) is FUZZ_BUILD/corpus/<target>; crashes,
# leaks, timeouts and out-of-memory inputs go to FUZZ_BUILD/artifacts/<target>/ and make the
# script exit 1. Keep each crasher as a regression test in tests/hardening/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
all_targets=(manifest voc rle pascal3d obj off sh3f exr dpm_model comp3)

if [[ ${1:-} == install ]]; then
  exec "$root/scripts/setup.sh" clang libclang-rt-14-dev
fi
if [[ $# -lt 1 || ! ${1} =~ ^[0-9]+$ ]]; then
  sed -n '2,12p' "$0" >&2
  exit 2
fi
seconds=$1
shift
targets=("$@")
((${#targets[@]})) || targets=("${all_targets[@]}")
build=${FUZZ_BUILD:-$root/build-fuzz}

command -v clang++ >/dev/null || { echo "[fuzz] clang++ missing: run scripts/fuzz.sh install" >&2; exit 1; }
CC=clang CXX=clang++ cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVIEWAUG_BUILD_FUZZ=ON \
  -DVIEWAUG_SANITIZE=ON -DVIEWAUG_BUILD_TESTS=OFF -DVIEWAUG_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build" -j"${JOBS:-2}" --target "${targets[@]/%/_fuzz}"

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$root/scripts/lsan.supp:print_suppressions=0}
failed=()
for t in "${targets[@]}"; do
  corpus=$build/corpus/$t
  artifacts=$build/artifacts/$t
  mkdir -p "$corpus" "$artifacts"
  cp -n "$root/fuzz/corpus/$t"/* "$corpus"/ 2>/dev/null || true
  echo "[fuzz] $t: ${seconds}s"
  log=$build/fuzz-$t.log
  # rss_limit 2 GiB = the project's memory budget; a single input may take 10 s at most.
  if "$build/fuzz/${t}_fuzz" "$corpus" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 \
       -max_len=8192 -print_final_stats=1 -artifact_prefix="$artifacts/" >"$log" 2>&1; then
    grep -E '^stat::number_of_executed_units|^#[0-9]+.*DONE' "$log" | tail -2 | sed "s/^/[fuzz] $t: /"
  else
    echo "[fuzz] $t FAILED: $(grep -m1 -E 'ERROR|SUMMARY|deadly' "$log" || tail -1 "$log")" >&2
    echo "[fuzz] $t: log $log, inputs in $artifacts" >&2
    failed+=("$t")
  fi
done
if ((${#failed[@]})); then
  echo "[fuzz] failed: ${failed[*]}" >&2
  exit 1
fi
echo "[fuzz] all ${#targets[@]} targets ran ${seconds}s without a crash, leak, timeout or OOM"
