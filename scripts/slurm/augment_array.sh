#!/usr/bin/env bash
# Runs `viewaug augment MANIFEST` as N Slurm array tasks plus a dependent merge job.
# Usage: scripts/slurm/augment_array.sh MANIFEST OUT N [extra viewaug augment args...]
#   task K (0 <= K < N): viewaug augment MANIFEST --out OUT/shard-K --shard K/N
#   then, after every task succeeded (--dependency=afterok:<array id>):
#            viewaug merge OUT/shard-0 ... OUT/shard-(N-1) --out OUT/merged
# The merged folder holds the same bytes as a single-process `viewaug augment` run (timing.json
# aside). Logs: OUT/logs/augment-<array id>_<K>.out and merge-<job id>.out.
# Prints "array <id>" and "merge <id>" on stdout.
# ALIGN_FIRST=1 (for a manifest with classes[].front_rear_vote, docs/cluster.md): first an array
# whose task K runs the same command with --align-only (logs OUT/logs/align-<id>_<K>.out), then
# the array above, after it (--dependency=afterok), with --align-from OUT/shard-K for every K,
# so that every object is aligned once; prints "align <id>" too. OUT must hold no comma.
# Environment:
#   VIEWAUG        the viewaug binary (default: `viewaug` on PATH, else build-release's)
#   SBATCH_ARGS    extra sbatch options for every job, e.g. "--partition=cpu --time=2:00:00"
#   ARRAY_ARGS     extra sbatch options for the array only, e.g. "--cpus-per-task=4 --mem=8G"
#                  (each task runs --threads $SLURM_CPUS_PER_TASK)
#   MERGE_ARGS     extra sbatch options for the merge job
# OUT must be on a file system every node sees. A "generated" dataset should be generated
# before (e.g. `viewaug augment MANIFEST --out OUT/prepare --max-objects 0`), so that the tasks
# do not all write it at once.
set -euo pipefail
if (($# < 3)); then
  awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
manifest=$(realpath "$1") out=$(realpath -m "$2") n=$3
shift 3
if ! [[ $n =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: N must be a positive integer, got '$n'" >&2
  exit 2
fi
[[ -f $manifest ]] || { echo "$0: $manifest: no such manifest" >&2; exit 2; }
viewaug=${VIEWAUG:-$(command -v viewaug || echo "$here/../../build-release/apps/viewaug/viewaug")}
viewaug=$(realpath "$viewaug")
[[ -x $viewaug ]] || { echo "$0: $viewaug is not executable (set VIEWAUG)" >&2; exit 2; }
command -v sbatch >/dev/null || { echo "$0: sbatch not found (is Slurm installed?)" >&2; exit 2; }
mkdir -p "$out/logs"
after=()
extra=()
if [[ ${ALIGN_FIRST:-0} == 1 ]]; then
  # shellcheck disable=SC2086
  align=$(sbatch --parsable --job-name=viewaug-align --array="0-$((n - 1))" \
          --output="$out/logs/align-%A_%a.out" ${SBATCH_ARGS:-} ${ARRAY_ARGS:-} \
          "$here/augment_task.sh" "$viewaug" "$manifest" "$out" "$n" "$@" --align-only)
  align=${align%%;*}
  echo "align $align"
  after=(--dependency="afterok:$align" --kill-on-invalid-dep=yes)
  for ((k = 0; k < n; ++k)); do extra+=(--align-from "$out/shard-$k"); done
fi
# ${a[@]+"${a[@]}"}: an empty array expands to nothing under set -u in every bash.
# shellcheck disable=SC2086  # *_ARGS are option lists, split on purpose
array=$(sbatch --parsable --job-name=viewaug-augment --array="0-$((n - 1))" ${after[@]+"${after[@]}"} \
        --output="$out/logs/augment-%A_%a.out" ${SBATCH_ARGS:-} ${ARRAY_ARGS:-} \
        "$here/augment_task.sh" "$viewaug" "$manifest" "$out" "$n" "$@" ${extra[@]+"${extra[@]}"}) ||
  { [[ -n ${align:-} ]] && scancel "$align"; echo "$0: sbatch of the augment array failed" >&2; exit 1; }
array=${array%%;*}  # --parsable prints "id[;cluster]"
# shellcheck disable=SC2086
merge=$(sbatch --parsable --job-name=viewaug-merge --dependency="afterok:$array" --kill-on-invalid-dep=yes \
        --output="$out/logs/merge-%j.out" ${SBATCH_ARGS:-} ${MERGE_ARGS:-} \
        "$here/merge_task.sh" "$viewaug" "$out" "$n")
merge=${merge%%;*}
echo "array $array"
echo "merge $merge"
