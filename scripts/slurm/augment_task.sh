#!/usr/bin/env bash
# One shard of a sharded `viewaug augment` run: the body of a Slurm array task or of a
# Kubernetes Indexed Job pod (docs/cluster.md).
# Usage: augment_task.sh VIEWAUG MANIFEST OUT N [extra viewaug augment args...]
# The shard index K is $SLURM_ARRAY_TASK_ID (Slurm) or $JOB_COMPLETION_INDEX (Kubernetes) or
# $VIEWAUG_SHARD; the task writes OUT/shard-K with `viewaug augment MANIFEST --shard K/N`.
# Threads: $SLURM_CPUS_PER_TASK when Slurm sets it, else $VIEWAUG_THREADS, else the manifest's.
# Rerunning a task (requeue, pod restart) resumes: finished items are skipped.
set -euo pipefail
if (($# < 4)); then
  echo "usage: $0 VIEWAUG MANIFEST OUT N [augment args...]" >&2
  exit 2
fi
viewaug=$1 manifest=$2 out=$3 n=$4
shift 4
k=${SLURM_ARRAY_TASK_ID:-${JOB_COMPLETION_INDEX:-${VIEWAUG_SHARD:-}}}
if [[ -z $k ]]; then
  echo "$0: no shard index (set by Slurm as SLURM_ARRAY_TASK_ID, by Kubernetes as JOB_COMPLETION_INDEX, or VIEWAUG_SHARD)" >&2
  exit 2
fi
threads=${SLURM_CPUS_PER_TASK:-${VIEWAUG_THREADS:-0}}
echo "[augment_task] shard $k/$n on $(hostname) with threads=$threads -> $out/shard-$k" >&2
exec "$viewaug" augment "$manifest" --out "$out/shard-$k" --shard "$k/$n" --threads "$threads" "$@"
