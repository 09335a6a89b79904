#!/usr/bin/env bash
# The sweeps' Slurm engine against a real Slurm: installs Debian's
# slurm-wlm and munge if missing, starts a one-node cluster on localhost
# (slurmctld + slurmd, proctrack/linuxproc, task/none, no accounting; as
# root), submits a sweep of tiny runs (2 seeds x 2 rewards) with `ipp sweep
# --engine slurm`, requeues one array task mid-run (Slurm sends it
# SIGTERM; it checkpoints and exits; the requeued task resumes it), waits,
# and checks: every point finished, the requeued run identical to an
# uninterrupted one (train.csv, validation.csv, model.bpk), so no episode
# lost or counted twice. Stops the daemons it started. A few minutes.
#
# Usage: scripts/test-slurm.sh [path/to/ipp]   (default target/release/ipp)
set -euo pipefail
cd "$(dirname "$0")/.."
IPP=$(realpath "${1:-target/release/ipp}")
[ -x "$IPP" ] || { echo "no ipp binary at $IPP (cargo build --release -p ipp-runner)" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "needs root (it starts slurmctld, slurmd and munged)" >&2; exit 2; }
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 || {
    apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; }
fi
work=$(mktemp -d /tmp/ipp-slurm.XXXXXX)
chmod 755 "$work"
host=$(hostname -s)
started=()
cleanup() {
  set +e
  export SLURM_CONF="$work/slurm.conf"
  scancel --quiet --user=root 2>/dev/null
  for p in "${started[@]}"; do kill "$p" 2>/dev/null; done
  sleep 1
  for p in "${started[@]}"; do kill -9 "$p" 2>/dev/null; done
  [ -n "${KEEP:-}" ] || rm -rf "$work"
}
trap cleanup EXIT

# munge: a fresh key in the work folder, its socket there too.
mkdir -p "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 700 "$work/munge"; chmod 400 "$work/munge/munge.key"
/usr/sbin/munged --force --key-file="$work/munge/munge.key" \
  --socket="$work/munge/munge.socket" --pid-file="$work/munge/munged.pid" \
  --log-file="$work/munge/munged.log" --seed-file="$work/munge/munge.seed"
sleep 0.5
started+=("$(cat "$work/munge/munged.pid")")

mkdir -p "$work/state" "$work/spool"
mem=$(awk '/MemTotal/ {print int($2 / 1024 / 2)}' /proc/meminfo)
cat > "$work/slurm.conf" <<CONF
ClusterName=ipp-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
KillWait=30
NodeName=$host CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$work/slurm.conf"
/usr/sbin/slurmctld -f "$SLURM_CONF"
/usr/sbin/slurmd -f "$SLURM_CONF"
sleep 1
started+=("$(cat "$work/slurmd.pid")" "$(cat "$work/slurmctld.pid")")
for _ in $(seq 60); do
  sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
  sleep 1
done
sinfo -h -o '%P %t %c' | grep -q idle || { echo "the node did not come up:"; tail -20 "$work/slurmd.log" "$work/slurmctld.log"; exit 1; }

# The sweep: tiny runs of 3000 steps (a few seconds each).
cat > "$work/base.toml" <<TOML
dataset = "datasets/intel-lab"
actions = [2, 1]
validation_fields = 2
validate_every = 600
checkpoint_every = 100000
[network]
conv = [2, 2]
scalar_width = 2
hidden = 8
[dqn]
total_timesteps = 3000
learning_starts = 20
buffer_size = 5000
learning_rate = 0.01
seed = 0
TOML
cat > "$work/sweep.toml" <<TOML
base = "$work/base.toml"
out = "$work/sweep"
[grid]
"dqn.seed" = [0, 1]
"reward.kind" = ["hallucination", "improvement"]
[slurm]
cpus-per-task = 1
time = "00:10:00"
TOML
out=$("$IPP" sweep --config "$work/sweep.toml" --engine slurm)
echo "$out"
job=$(echo "$out" | awk '/Submitted batch job/ {print $4}')
[ -n "$job" ] || { echo "no job id in: $out"; exit 1; }
point=$(sed -n 2p "$work/sweep/points.txt" | cut -f1)
run="$work/sweep/$point"
# Requeue task 1 once its run has logged some episodes.
for _ in $(seq 600); do
  [ -f "$run/train.csv" ] && [ "$(wc -l < "$run/train.csv")" -ge 20 ] && break
  sleep 0.1
done
[ -f "$run/train.csv" ] || { echo "task 1 never started"; squeue; tail -20 "$work/slurmctld.log"; exit 1; }
scontrol requeue "${job}_1"
echo "requeued ${job}_1 at $(wc -l < "$run/train.csv") train.csv lines"
for _ in $(seq 600); do
  [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
  sleep 1
done
[ -z "$(squeue -h -j "$job")" ] || { echo "the array did not finish:"; squeue; exit 1; }
"$IPP" sweep report "$work/sweep"
test "$(grep -c ',finished,3000,' "$work/sweep/report.csv")" = 4 || { cat "$work/sweep/report.csv"; exit 1; }
grep -q '(a stop signal)' "$run/train.log" || { echo "task 1 was not stopped by the requeue:"; cat "$run/train.log"; exit 1; }
grep -q 'resumed' "$run/train.log" || grep -qi 'resum' "$run/train.log" || { cat "$run/train.log"; exit 1; }
"$IPP" train --config "$work/sweep/configs/$point.toml" --out "$work/straight" >/dev/null
for f in train.csv validation.csv model.bpk; do
  cmp "$run/$f" "$work/straight/$f" || { echo "$f: the requeued run differs from an uninterrupted one"; exit 1; }
done
echo "slurm: 4 points finished; ${job}_1 requeued mid-run and resumed, identical to an uninterrupted run"
