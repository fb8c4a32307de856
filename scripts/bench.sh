#!/usr/bin/env bash
# Builds in Release, runs every benchmark program and writes bench.json: one object mapping
# each figure name to a number (medians over repetitions), plus the machine: its core count,
# the build type, the instruction set of the dispatched kernels ("isa": avx512, avx2 or scalar;
# VIEWAUG_ISA=avx2 measures the AVX2 path on an AVX-512 machine), the CPU model and its
# AVX-512 / AVX2 flags. Compare figures across machines only with these in view.
# Usage: scripts/bench.sh [OUTPUT_JSON]   (default: bench.json at the repository root)
# Environment: BENCH_FILTER (regex passed as --benchmark_filter), BENCH_REPETITIONS (default 5),
# BENCH_EXPERIMENTS (whole-loop figures, see below), BENCH_MICRO=0 (skip the benchmark programs:
# only the whole-loop figures are measured, and they update OUTPUT_JSON's other figures instead
# of replacing them), BENCH_BUILD=DIR (use that existing build as it is instead of building
# build-release; its build type goes in bench.json as "build_type").
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/bench.json}
"$root/scripts/setup.sh"
if [[ -n ${BENCH_BUILD:-} ]]; then
  build=$(cd "$BENCH_BUILD" && pwd)
  build_type=$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build/CMakeCache.txt")
else
  build=$root/build-release
  build_type=Release
  BUILD_TYPE=Release "$root/scripts/build.sh" "$build" -DVIEWAUG_BUILD_TESTS=OFF
fi
raw=$(mktemp -d)
trap 'rm -rf "$raw"' EXIT
reps=${BENCH_REPETITIONS:-5}
# The end-to-end harnesses (alignment on viewbench-cars) take minutes per run: one repetition
# on a reduced set unless asked otherwise.
export ALIGN_BENCH_SAMPLES=${ALIGN_BENCH_SAMPLES:-64}
export ALIGN_BENCH_TEST_POS=${ALIGN_BENCH_TEST_POS:-10}
micro=${BENCH_MICRO:-1}
for bin in "$build"/benchmarks/*_bench; do
  [[ $micro == 1 ]] || break
  [[ -x $bin ]] || continue
  name=$(basename "$bin")
  echo "[bench] $name" >&2
  r=$reps
  [[ $name == align_bench || $name == augment_bench ]] && r=1
  "$bin" --benchmark_repetitions="$r" --benchmark_report_aggregates_only=true \
         --benchmark_format=json --benchmark_out="$raw/$name.json" --benchmark_out_format=json \
         ${BENCH_FILTER:+--benchmark_filter="$BENCH_FILTER"} >/dev/null
done
# Whole-loop figures (build-db + experiment from scratch, tens of minutes each): only when asked,
# BENCH_EXPERIMENTS=multi (viewbench-multi: experiment_multi_min) and/or cars (viewbench-cars:
# experiment_cars_min), comma-separated. Each runs in a fresh temporary output folder.
exps=${BENCH_EXPERIMENTS:-}
for exp in ${exps//,/ }; do
  case $exp in
    multi) manifest=$root/datasets_manifest/examples/viewbench-multi.json; figure=experiment_multi_min ;;
    cars) manifest=$root/datasets_manifest/examples/viewbench-cars.json; figure=experiment_cars_min ;;
    *) echo "[bench] BENCH_EXPERIMENTS: unknown experiment '$exp' (multi, cars)" >&2; exit 2 ;;
  esac
  work=$(mktemp -d)
  python3 - "$manifest" "$work" > "$work/m.json" <<'PY'
import json, os, sys
m = json.load(open(sys.argv[1]))
base = os.path.dirname(os.path.abspath(sys.argv[1]))
for d in m["datasets"]:
    d["root"] = os.path.normpath(os.path.join(base, d["root"]))
m["output"]["dir"] = os.path.join(sys.argv[2], "out")
m.pop("$schema", None)
json.dump(m, sys.stdout, indent=2)
PY
  echo "[bench] $figure: build-db + experiment of $manifest in $work" >&2
  t0=$(date +%s.%N)
  "$build/apps/viewaug/viewaug" build-db "$work/m.json" -q >&2
  "$build/apps/viewaug/viewaug" experiment "$work/m.json" -q > "$work/results.txt"
  t1=$(date +%s.%N)
  python3 -c "import sys; print('{\"benchmarks\": [{\"name\": \"$figure\", \"$figure\": %.2f}]}' % ((float(sys.argv[2]) - float(sys.argv[1])) / 60))" \
    "$t0" "$t1" > "$raw/zz_$figure.json"
  # Kept beside bench.json: the table, and where the minutes went (every stage, model and step).
  cp "$work/out/experiment/results.json" "$root/$figure.results.json" 2>/dev/null || true
  cp "$work/out/experiment/timing.json" "$root/$figure.timing.json" 2>/dev/null || true
  isa=$("$build/apps/viewaug/viewaug" --version | sed -n 's/^isa //p')
  echo "{\"benchmarks\": [], \"context\": {\"isa\": \"$isa\"}}" > "$raw/zz_${figure}_isa.json"
  rm -rf "$work"
done
# Collect: for each benchmark's median aggregate, every user counter named like a figure
# (lower-case with underscores) becomes a bench.json entry.
python3 - "$raw" "$out" "$micro" "$build_type" <<'PY'
import json, os, sys, glob
raw, out, micro, build_type = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4]
figures = {}
if micro != "1" and os.path.exists(out):  # whole-loop figures only: keep the others
    figures = json.load(open(out))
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
figures["build_type"] = build_type
# The machine facts of benchmarks/bench_context.cc (the same in every program of one run).
for f in sorted(glob.glob(os.path.join(raw, "*_bench.json")) + glob.glob(os.path.join(raw, "zz_*_isa.json"))):
    text = open(f).read()
    if text.strip():
        ctx = json.loads(text).get("context", {})
        for k in ("isa", "cpu_model"):
            if k in ctx:
                figures[k] = ctx[k]
        for k in ("cpu_avx512", "cpu_avx2"):
            if k in ctx:
                figures[k] = int(ctx[k])
if "cpu_model" not in figures:  # whole-loop figures only: the CPU from /proc/cpuinfo
    for line in open("/proc/cpuinfo"):
        if line.startswith("model name"):
            figures["cpu_model"] = line.split(":", 1)[1].strip()
            break
json.dump(dict(sorted(figures.items())), open(out, "w"), indent=2)
print(f"[bench] wrote {out} ({len(figures)} figures)", file=sys.stderr)
PY
