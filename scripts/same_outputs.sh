#!/usr/bin/env bash
# Runs one fixed job with two viewaug binaries and compares every output byte for byte: for
# refactors that must not change behaviour (issue 17). Needs only Debian data (the demo's).
# Usage: scripts/same_outputs.sh OLD_VIEWAUG NEW_VIEWAUG [WORK_DIR]
# The job, run by each binary into WORK_DIR/{old,new}:
#   1. `viewaug demo`: generates the demo benchmark, augments it, runs its experiment
#      (results.json, models, detections, report);
#   2. `augment` of 4 objects of the demo's side set with VOC, COCO and YOLO output;
#   3. `train` (N = 1) on the side set and `detect` on the test set (a comp3 file).
# Compared: every file, less timing.json and the log files. Exit 0 when all are identical.
set -euo pipefail
if (($# < 2)); then
  sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
old=$(realpath "$1")
new=$(realpath "$2")
work=${3:-$(mktemp -d)}
mkdir -p "$work"
for side in old new; do
  bin=$old
  [[ $side == new ]] && bin=$new
  # Both run in the same folder (outputs name their own paths, and cache keys hash them), then
  # the result is moved to WORK_DIR/{old,new}.
  d=$work/run
  rm -rf "$d" "${work:?}/$side"
  mkdir -p "$d"
  echo "[same_outputs] $side: $bin" >&2
  "$bin" demo --out "$d/demo" --threads 2 -q > "$d/demo.log"
  python3 - "$d" <<'PY'
import json, sys
d = sys.argv[1]
m = json.load(open(d + "/demo/manifest.json"))
m["output"] = {"dir": d + "/aug4", "formats": ["voc", "coco", "yolo"]}
m.pop("experiment", None)
json.dump(m, open(d + "/demo/aug4.json", "w"), indent=2)  # beside manifest.json: same relative roots
PY
  "$bin" augment "$d/demo/aug4.json" --max-objects 4 --threads 2 -q > "$d/aug4.log"
  root=$(dirname "$(dirname "$(dirname "$(find "$d/demo" -path '*/ImageSets/Main/train_side.txt' | sort | head -1)")")")
  "$bin" train --voc "$root" --set train_side --negatives-set train_neg --class car --components 1 --parts 0 \
    --out "$d/car.dpm" -q > "$d/train.log"
  "$bin" detect --model "$d/car.dpm" --voc "$root" --set test --out "$d/car_test.txt" -q > "$d/detect.log"
  mv "$d" "$work/$side"
done
if diff -r -q -x timing.json -x '*.log' -x aug4.json "$work/old" "$work/new"; then
  n=$(find "$work/new" -type f ! -name timing.json ! -name '*.log' | wc -l)
  echo "[same_outputs] identical: $n files ($work)"
else
  echo "[same_outputs] outputs differ ($work)" >&2
  exit 1
fi
