#!/usr/bin/env bash
# The merge step of a sharded run: joins OUT/shard-0 .. OUT/shard-(N-1) into OUT/merged.
# Usage: merge_task.sh VIEWAUG OUT N
# The shard folders are named explicitly (not OUT/shard-*), so stale folders of an earlier run
# with a larger N are never merged in.
set -euo pipefail
if (($# != 3)); then
  echo "usage: $0 VIEWAUG OUT N" >&2
  exit 2
fi
viewaug=$1 out=$2 n=$3
shards=()
for ((k = 0; k < n; ++k)); do shards+=("$out/shard-$k"); done
exec "$viewaug" merge "${shards[@]}" --out "$out/merged"
