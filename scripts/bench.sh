#!/usr/bin/env bash
# Builds in Release, runs every benchmark program and writes bench.json: one object mapping
# each figure name to a number (medians over repetitions), plus the machine's core count.
# Usage: scripts/bench.sh [OUTPUT_JSON]   (default: bench.json at the repository root)
# Environment: BENCH_FILTER (regex passed as --benchmark_filter), BENCH_REPETITIONS (default 5).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/bench.json}
"$root/scripts/setup.sh"
build=$root/build-release
BUILD_TYPE=Release "$root/scripts/build.sh" "$build" -DVIEWAUG_BUILD_TESTS=OFF
raw=$(mktemp -d)
trap 'rm -rf "$raw"' EXIT
reps=${BENCH_REPETITIONS:-5}
# The end-to-end harnesses (alignment on viewbench-cars) take minutes per run: one repetition
# on a reduced set unless asked otherwise.
export ALIGN_BENCH_SAMPLES=${ALIGN_BENCH_SAMPLES:-64}
export ALIGN_BENCH_TEST_POS=${ALIGN_BENCH_TEST_POS:-10}
for bin in "$build"/benchmarks/*_bench; do
  [[ -x $bin ]] || continue
  name=$(basename "$bin")
  echo "[bench] $name" >&2
  r=$reps
  [[ $name == align_bench || $name == augment_bench ]] && r=1
  "$bin" --benchmark_repetitions="$r" --benchmark_report_aggregates_only=true \
         --benchmark_format=json --benchmark_out="$raw/$name.json" --benchmark_out_format=json \
         ${BENCH_FILTER:+--benchmark_filter="$BENCH_FILTER"} >/dev/null
done
# Collect: for each benchmark's median aggregate, every user counter named like a figure
# (lower-case with underscores) becomes a bench.json entry.
python3 - "$raw" "$out" <<'PY'
import json, os, sys, glob
raw, out = sys.argv[1], sys.argv[2]
figures = {}
for f in sorted(glob.glob(os.path.join(raw, "*.json"))):
    text = open(f).read()
    if not text.strip():  # no benchmark of this program matched BENCH_FILTER
        continue
    data = json.loads(text)
    for b in data.get("benchmarks", []):
        if b.get("aggregate_name") not in (None, "median"):
            continue
        for k, v in b.items():
            if isinstance(v, (int, float)) and k.islower() and "_" in k and k not in (
                    "real_time", "cpu_time", "iterations", "repetitions", "repetition_index",
                    "family_index", "per_family_instance_index", "threads"):
                figures[k] = v
figures["cores"] = os.cpu_count()
json.dump(dict(sorted(figures.items())), open(out, "w"), indent=2)
print(f"[bench] wrote {out} ({len(figures)} figures)", file=sys.stderr)
PY
