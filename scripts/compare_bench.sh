#!/usr/bin/env bash
# Before/after speed of two revisions in one run ("no hot path more than 2% slower"): builds
# each revision's benchmarks in Release in its own git worktree, then runs the hot-path
# benchmarks of both alternately (A B A B ...) and prints, per benchmark, the median over the
# rounds of each side and their ratio. Run it on an otherwise idle machine; quote the machine.
# Usage: scripts/compare_bench.sh REV_BEFORE REV_AFTER [ROUNDS (default 3)]
# Environment: WORK (default a new temporary folder) holds the worktrees, builds and raw JSON;
# COMPARE_FILTERS overrides the benchmarks, as "program=regex;program=regex".
set -euo pipefail
if (($# < 2)); then
  sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
root=$(cd "$(dirname "$0")/.." && pwd)
rounds=${3:-3}
work=${WORK:-$(mktemp -d)}
mkdir -p "$work/raw"
filters=${COMPARE_FILTERS:-"fhog=BM_FhogOurs|BM_FhogPyramid;dpm=BM_DpmDetect/|BM_DpmDetectCascade/interval:3;render=BM_RenderGBuffer512|BM_RenderShadedNoAo512|BM_RenderRadiance512;synth=BM_Guided512|BM_RmView512/"}
"$root/scripts/setup.sh"
sides=(a b)
revs=("$1" "$2")
for i in 0 1; do
  s=${sides[$i]}
  if [[ ! -d $work/$s ]]; then git -C "$root" worktree add -q --detach "$work/$s" "${revs[$i]}"; fi
  echo "[compare] building ${revs[$i]} in $work/$s" >&2
  (cd "$work/$s" && BUILD_TYPE=Release scripts/build.sh build-release -DVIEWAUG_BUILD_TESTS=OFF > "$work/build_$s.log" 2>&1) ||
    { echo "[compare] build of ${revs[$i]} failed: $work/build_$s.log" >&2; exit 1; }
done
IFS=';' read -ra pairs <<< "$filters"
for ((r = 1; r <= rounds; ++r)); do
  for s in "${sides[@]}"; do
    for p in "${pairs[@]}"; do
      prog=${p%%=*}
      bin=$work/$s/build-release/benchmarks/${prog}_bench
      [[ -x $bin ]] || { echo "[compare] $s: no ${prog}_bench" >&2; continue; }
      "$bin" --benchmark_filter="${p#*=}" --benchmark_format=json --benchmark_out_format=json \
        --benchmark_out="$work/raw/${prog}_${s}_$r.json" > /dev/null 2>> "$work/run.log"
    done
  done
  echo "[compare] round $r of $rounds done" >&2
done
python3 - "$work/raw" "$1" "$2" <<'PY'
import collections, glob, json, statistics, sys
raw, before, after = sys.argv[1:4]
t = collections.defaultdict(lambda: collections.defaultdict(list))
for f in glob.glob(raw + "/*.json"):
    side = f.rsplit("_", 2)[1]
    for b in json.load(open(f))["benchmarks"]:
        if b.get("run_type") != "aggregate":
            t[b["name"]][side].append(b["real_time"])
print(f"| benchmark | before ({before}) | after ({after}) | after / before |")
print("|---|---|---|---|")
for name in sorted(t):
    a, b = t[name]["a"], t[name]["b"]
    if a and b:
        ma, mb = statistics.median(a), statistics.median(b)
        print(f"| {name} | {ma:.4g} | {mb:.4g} | {mb / ma:.3f} |")
PY
echo "[compare] worktrees and raw figures in $work (git worktree remove them when done)" >&2
