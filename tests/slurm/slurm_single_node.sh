#!/usr/bin/env bash
# A real single-node Slurm on localhost runs scripts/slurm/augment_array.sh (a 4-task array +
# a dependent merge job) on a tiny generated benchmark; the merged output must equal a
# single-process `viewaug augment` run byte for byte (timing.json excluded).
# Usage: tests/slurm/slurm_single_node.sh VIEWAUG_BINARY [SCRATCH_DIR]
# Exit: 0 pass, 1 fail, 77 skip (printed reason: slurm/munge cannot be installed or started,
# or the test data packages are missing). Installs slurm-wlm + munge with apt-get when missing
# and running as root. Configuration follows /work/shared/notes/slurm-single-node.md: a private
# slurm.conf (SLURM_CONF) under the scratch folder, own ports; the daemons it starts are stopped
# by their pid files at exit. Runs are serialized by a lock (one test cluster at a time).
set -uo pipefail
SKIP=77
own_dir=0  # the scratch folder is ours to delete (not given on the command line)
skip() {
  echo "SKIP: $*"
  if declare -F stop_daemons >/dev/null; then stop_daemons; trap - EXIT; fi
  ((own_dir)) && rm -rf "$dir"
  exit $SKIP
}
fail() { echo "FAIL: $*"; exit 1; }
(($# >= 1)) || { echo "usage: $0 VIEWAUG_BINARY [SCRATCH_DIR]"; exit 2; }
viewaug=$(realpath "$1")
[[ -x $viewaug ]] || fail "$viewaug is not executable"
src=$(cd "$(dirname "$0")/../.." && pwd)
if [[ -n ${2:-} ]]; then dir=$2; else dir=$(mktemp -d /tmp/viewaug-slurm-XXXXXX); own_dir=1; fi
mkdir -p "$dir"
dir=$(realpath "$dir")
echo "[slurm-test] scratch folder $dir"

for f in /usr/share/sweethome3d/furniture/Scopia.sh3f /usr/share/blender/datafiles/studiolights/world/city.exr \
         /usr/share/doc/opencv-doc/examples/data/home.jpg; do
  [[ -e $f ]] || skip "$f missing (scripts/setup.sh installs sweethome3d-furniture, blender-data, opencv-doc)"
done

# --- install -----------------------------------------------------------------------------
have_slurm() { command -v slurmctld && command -v slurmd && command -v sbatch && command -v munged; } >/dev/null 2>&1
if ! have_slurm; then
  if [[ $(id -u) -ne 0 ]]; then skip "slurm-wlm/munge are not installed and this is not root (apt-get install slurm-wlm munge)"; fi
  command -v apt-get >/dev/null || skip "slurm-wlm/munge are not installed and there is no apt-get"
  echo "[slurm-test] installing slurm-wlm munge"
  # policy-rc.d 101: packages must not start their services (we start private daemons).
  prc=/usr/sbin/policy-rc.d made_prc=0
  if [[ ! -e $prc ]]; then printf '#!/bin/sh\nexit 101\n' >"$prc"; chmod +x "$prc"; made_prc=1; fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >"$dir/apt.log" 2>&1 ||
    { DEBIAN_FRONTEND=noninteractive apt-get update -q >>"$dir/apt.log" 2>&1 &&
      DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge >>"$dir/apt.log" 2>&1; }
  rc=$?
  ((made_prc)) && rm -f "$prc"
  ((rc == 0)) || { tail -5 "$dir/apt.log"; skip "apt-get install slurm-wlm munge failed (log: $dir/apt.log)"; }
  have_slurm || skip "slurm-wlm installed but slurmctld/slurmd/sbatch/munged are not on PATH"
fi
[[ $(id -u) -eq 0 ]] || skip "starting munged/slurmctld/slurmd as configured here needs root (SlurmUser=root)"

# One test cluster at a time on this machine.
exec 9>/tmp/viewaug-slurm-test.lock
flock -w 900 9 || skip "another slurm test held /tmp/viewaug-slurm-test.lock for 15 minutes"

# --- munge -------------------------------------------------------------------------------
started_munged=0
munge_ok() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }
if ! munge_ok; then
  mkdir -p /etc/munge /var/log/munge /run/munge /var/lib/munge
  [[ -f /etc/munge/munge.key ]] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
  chown -R munge:munge /etc/munge /var/log/munge /run/munge /var/lib/munge 2>/dev/null
  chmod 400 /etc/munge/munge.key
  # munged drops to the munge user when started as root (Debian's build); --force ignores a stale socket.
  munged --force >"$dir/munged.out" 2>&1 || { cat "$dir/munged.out"; skip "munged would not start"; }
  started_munged=1
  for _ in $(seq 50); do munge_ok && break; sleep 0.1; done
  munge_ok || skip "munged started but munge -n | unmunge fails"
fi

# --- slurm.conf (real paths: slurm.conf does not expand variables) ------------------------
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
ctld_port=$(free_port) d_port=$(free_port)
[[ $ctld_port != "$d_port" ]] || d_port=$((ctld_port + 1))
cpus=$(nproc)
mkdir -p "$dir/state" "$dir/spool" "$dir/log"
cat >"$dir/slurm.conf" <<CONF
ClusterName=viewaugtest
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/ctld.log
SlurmdLogFile=$dir/log/d.log
SlurmctldPort=$ctld_port
SlurmdPort=$d_port
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MinJobAge=600
NodeName=localhost CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$dir/slurm.conf

stop_daemons() {
  if [[ -n ${SLURM_CONF:-} ]] && command -v scancel >/dev/null; then scancel --quiet -u root 2>/dev/null; fi
  for f in "$dir/slurmd.pid" "$dir/slurmctld.pid"; do
    [[ -f $f ]] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
  done
  if ((started_munged)) && [[ -f /run/munge/munged.pid ]]; then kill "$(cat /run/munge/munged.pid)" 2>/dev/null; fi
}
trap stop_daemons EXIT

slurmctld -f "$SLURM_CONF" >"$dir/log/ctld.out" 2>&1 || { tail -5 "$dir/log/ctld.log" 2>/dev/null; skip "slurmctld would not start"; }
slurmd -f "$SLURM_CONF" -N localhost >"$dir/log/d.out" 2>&1 || { tail -5 "$dir/log/d.log" 2>/dev/null; skip "slurmd would not start"; }
ok=0
for _ in $(seq 100); do
  state=$(sinfo -h -N -n localhost -o '%t' 2>/dev/null | head -1)
  [[ $state == idle* ]] && { ok=1; break; }
  sleep 0.2
done
((ok)) || { sinfo 2>&1; tail -5 "$dir/log/ctld.log" "$dir/log/d.log" 2>/dev/null; skip "the node did not become idle (state '${state:-none}')"; }
echo "[slurm-test] cluster up: $(sinfo -h -o '%P %a %D %t %N' | head -1)"

# --- the run -----------------------------------------------------------------------------
cat >"$dir/m.json" <<JSON
{
  "seed": 11,
  "datasets": [{"name": "tiny", "format": "generated", "root": "bench",
                "generate": {"models": ["sh3d:Scopia/van"],
                             "envmaps": ["/usr/share/blender/datafiles/studiolights/world/city.exr"],
                             "backgrounds": ["/usr/share/doc/opencv-doc/examples/data/home.jpg"],
                             "size": [160, 120], "train_side": 5, "train_neg": 1, "test_pos": 0, "test_neg": 0}}],
  "classes": [{"name": "car", "models": ["sh3d:Scopia/suv"]}],
  "sets": {"augment": ["train_side"]},
  "alignment": {"source": "annotation"},
  "synthesis": {"method": "reflectance-map", "resolution": 160},
  "render": {"ao_samples": 4},
  "views": {"count": 3, "elevation": [20, 60]},
  "composite": {"mode": "paste-inpainted"},
  "output": {"dir": "unused", "formats": ["voc", "coco", "yolo"]}
}
JSON
# The single-process reference; it also generates the benchmark, so the array tasks only read it.
"$viewaug" augment "$dir/m.json" --out "$dir/single" --threads 2 -q >"$dir/single.log" 2>&1 ||
  { cat "$dir/single.log"; fail "the single-process viewaug augment failed"; }
ids=$(VIEWAUG=$viewaug ARRAY_ARGS="--cpus-per-task=1" "$src/scripts/slurm/augment_array.sh" "$dir/m.json" "$dir/sharded" 4 -q) ||
  fail "augment_array.sh could not submit"
echo "$ids"
array=$(awk '$1 == "array" {print $2}' <<<"$ids") merge=$(awk '$1 == "merge" {print $2}' <<<"$ids")
[[ -n $array && -n $merge ]] || fail "augment_array.sh printed no job ids"
for ((t = 0; t < 1800; ++t)); do
  [[ -z $(squeue -h -j "$array,$merge" 2>/dev/null) ]] && break
  sleep 0.5
done
[[ -z $(squeue -h -j "$array,$merge" 2>/dev/null) ]] && done_in_time=1 || done_in_time=0
job_state() { scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | sort -u | tr '\n' ' '; }
echo "[slurm-test] array $array: $(job_state "$array"); merge $merge: $(job_state "$merge")"
((done_in_time)) || { squeue; fail "jobs still queued or running after 15 minutes"; }
for f in "$dir"/sharded/logs/*.out; do echo "--- $f"; cat "$f"; done
[[ $(job_state "$array") == "JobState=COMPLETED " ]] || fail "the array tasks did not all complete"
[[ $(job_state "$merge") == "JobState=COMPLETED " ]] || fail "the merge job did not complete"
# Each task ran its own shard: shard-K/timing.json says shard K of 4.
for k in 0 1 2 3; do
  python3 - "$dir/sharded/shard-$k/timing.json" "$k" <<'PY' || fail "shard-$k was not written by task $k of 4"
import json, sys
t = json.load(open(sys.argv[1]))
sys.exit(0 if (t["shard"], t["num_shards"]) == (int(sys.argv[2]), 4) else 1)
PY
done
n_synth=$(wc -l <"$dir/single/ImageSets/Main/synth.txt")
((n_synth == 15)) || fail "the reference run wrote $n_synth synthetic images, expected 5 x 3"
if ! diff -r --exclude=timing.json "$dir/single" "$dir/sharded/merged" >"$dir/diff.txt"; then
  head -20 "$dir/diff.txt"
  fail "merged output of the 4-task Slurm array differs from the single-process run"
fi
files=$(find "$dir/single" -type f ! -name timing.json | wc -l)
echo "[slurm-test] 4 Slurm array tasks + merge job = single-process output ($files files, $n_synth synthetic images identical)"

# The two-phase run (ALIGN_FIRST=1: an --align-only array, then the array with --align-from every
# shard, then the merge): the same bytes again.
ids=$(ALIGN_FIRST=1 VIEWAUG=$viewaug ARRAY_ARGS="--cpus-per-task=1" "$src/scripts/slurm/augment_array.sh" "$dir/m.json" "$dir/two_phase" 4 -q) ||
  fail "augment_array.sh (ALIGN_FIRST=1) could not submit"
echo "$ids"
align=$(awk '$1 == "align" {print $2}' <<<"$ids") array=$(awk '$1 == "array" {print $2}' <<<"$ids") merge=$(awk '$1 == "merge" {print $2}' <<<"$ids")
[[ -n $align && -n $array && -n $merge ]] || fail "augment_array.sh (ALIGN_FIRST=1) printed no align / array / merge ids"
for ((t = 0; t < 1800; ++t)); do
  [[ -z $(squeue -h -j "$align,$array,$merge" 2>/dev/null) ]] && break
  sleep 0.5
done
echo "[slurm-test] align $align: $(job_state "$align"); array $array: $(job_state "$array"); merge $merge: $(job_state "$merge")"
[[ -z $(squeue -h -j "$align,$array,$merge" 2>/dev/null) ]] || { squeue; fail "two-phase jobs still queued or running after 15 minutes"; }
for j in "$align" "$array" "$merge"; do
  [[ $(job_state "$j") == "JobState=COMPLETED " ]] || { for f in "$dir"/two_phase/logs/*.out; do echo "--- $f"; cat "$f"; done; fail "two-phase job $j did not complete"; }
done
[[ ! -e $dir/two_phase/shard-0/ALIGN_ONLY ]] || fail "shard-0 still holds the --align-only marker after its full run"
if ! diff -r --exclude=timing.json "$dir/single" "$dir/two_phase/merged" >"$dir/diff2.txt"; then
  head -20 "$dir/diff2.txt"
  fail "merged output of the two-phase Slurm run differs from the single-process run"
fi
echo "[slurm-test] PASS: 4 Slurm array tasks + merge job, and the two-phase run (ALIGN_FIRST=1), = single-process output ($files files, $n_synth synthetic images identical)"
stop_daemons
trap - EXIT
((own_dir)) && rm -rf "$dir"
exit 0
