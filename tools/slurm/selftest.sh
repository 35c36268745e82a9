#!/usr/bin/env bash
# Self-test of the Slurm recipes on this machine: installs Debian's slurm-wlm and munge when
# they are missing (needs root and the Debian registry), starts a one-node cluster (munged,
# slurmctld and slurmd on localhost, a private configuration in a temporary folder), and
# * submits the quick Figure 2c sweep (16 points) with submit-sweep.sh as a job array plus its
#   merge job, and checks the merged sweep.csv against a single-process `mefsim sweep` of the
#   same file bit for bit (the wall-time column aside);
# * submits the documented fit with submit-fit.sh as an array of 4 grid shards plus its
#   finishing job, and checks its summary.json against a single-process `mefsim fit` bit for
#   bit (the wall-time fields aside).
# Prints the wall time of each stage.
#
#   tools/slurm/selftest.sh [SWEEP.toml [FIT.toml]]
#       (defaults: sweeps/fig2c-quick.toml, fits/synthetic-optical-map.toml)
#
# STAGES selects (default "sweep fit"). MEFSIM names the binary (default: target/release/mefsim,
# built if missing); KEEP=1 keeps the cluster's folder (configuration, logs, every output)
# after a pass.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
SWEEP="$(realpath "${1:-$ROOT/sweeps/fig2c-quick.toml}")"
FIT="$(realpath "${2:-$ROOT/fits/synthetic-optical-map.toml}")"
STAGES="${STAGES:-sweep fit}"
started=$(date +%s)
stage() { echo "selftest: $(( $(date +%s) - started )) s: $*"; }

if ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    stage "installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi
MEFSIM="${MEFSIM:-$ROOT/target/release/mefsim}"
if [ ! -x "$MEFSIM" ]; then
    stage "building mefsim"
    (cd "$ROOT" && cargo build --release --quiet)
fi
MEFSIM="$(realpath "$MEFSIM")"
export MEFSIM

WORK="$(mktemp -d /tmp/mefsim-slurm.XXXXXX)"
PIDS=()
cleanup() {
    for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
}
trap cleanup EXIT
mkdir -p "$WORK/state" "$WORK/spool" "$WORK/munge"
NODE="$(hostname -s)"
CPUS="$(nproc)"
export SLURM_CONF="$WORK/slurm.conf"
cat > "$SLURM_CONF" <<CONF
ClusterName=mefsim-selftest
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MinJobAge=600
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=$CPUS State=UNKNOWN
PartitionName=selftest Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
CONF

stage "starting munged, slurmctld and slurmd in $WORK"
# A private munge socket, so that a system munged (if any) is left alone.
SOCKET="$WORK/munge/munge.socket"
munged --force --socket="$SOCKET" --pid-file="$WORK/munge/munged.pid" \
    --log-file="$WORK/munge/munged.log" --seed-file="$WORK/munge/seed"
PIDS+=("$(cat "$WORK/munge/munged.pid")")
cat >> "$SLURM_CONF" <<CONF
AuthInfo=socket=$SOCKET
CONF
slurmctld -D -i -f "$SLURM_CONF" >"$WORK/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -f "$SLURM_CONF" >"$WORK/slurmd.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 60); do
    if sinfo -h -o %T 2>/dev/null | grep -q idle; then break; fi
    sleep 1
done
sinfo -h -o %T | grep -q idle || {
    echo "selftest: the node did not come up; logs in $WORK" >&2
    tail -n 20 "$WORK/slurmctld.log" "$WORK/slurmd.log" >&2 || true
    exit 1
}
stage "cluster up: $(sinfo -h -o '%P %D node(s) %c cpus %T')"

cd "$WORK"
sweep_stage() {
    stage "single-process sweep of $SWEEP"
    "$MEFSIM" sweep "$SWEEP" --out "$WORK/single" >/dev/null 2>"$WORK/single.log"
    stage "single-process sweep done; submitting the array"
    local ids merge rows
    ids=$("$ROOT/tools/slurm/submit-sweep.sh" "$SWEEP" "$WORK/array" 2)
    echo "selftest: $ids"
    merge="${ids##* }"
    while squeue -h -j "$merge" 2>/dev/null | grep -q .; do sleep 2; done
    stage "array and merge jobs finished: $(grep -h 'points have results' "$WORK/array/slurm/merge.out")"
    if diff <(strip_wall "$WORK/single/sweep.csv") <(strip_wall "$WORK/array/sweep.csv") >"$WORK/diff.txt"; then
        rows=$(($(wc -l < "$WORK/array/sweep.csv") - 1))
        stage "PASS: the array's sweep.csv equals the single-process one bit for bit ($rows points)"
    else
        cat "$WORK/diff.txt" >&2
        stage "FAIL: the merged tables differ (outputs in $WORK)"
        exit 1
    fi
}

strip_wall() {
    local col
    col=$(head -1 "$1" | tr ',' '\n' | grep -n '^wall_seconds$' | cut -d: -f1)
    cut -d, -f"1-$((col - 1)),$((col + 1))-" "$1"
}

# summary.json of a fit without its wall-time fields (one per line in the pretty JSON).
strip_fit_wall() {
    grep -v -E '^  "(wall_seconds|wall_seconds_total|calls)": ' "$1"
}

fit_stage() {
    stage "single-process fit of $FIT"
    "$MEFSIM" fit "$FIT" --out "$WORK/fit-single" >/dev/null 2>"$WORK/fit-single.log"
    stage "single-process fit done; submitting 4 shards and the finishing job"
    local ids finish
    ids=$("$ROOT/tools/slurm/submit-fit.sh" "$FIT" "$WORK/fit-array" 4)
    echo "selftest: $ids"
    finish="${ids##* }"
    while squeue -h -j "$finish" 2>/dev/null | grep -q .; do sleep 2; done
    stage "array and finishing jobs finished: $(grep -h 'evaluations (' "$WORK/fit-array/slurm/finish.out")"
    grep -h 'fit: shard' "$WORK"/fit-array/slurm/shard-*.out | sed 's/^/selftest:   /'
    if diff <(strip_fit_wall "$WORK/fit-single/summary.json") \
        <(strip_fit_wall "$WORK/fit-array/summary.json") >"$WORK/fit-diff.txt"; then
        stage "PASS: the sharded fit's summary.json equals the single-process one bit for bit"
    else
        cat "$WORK/fit-diff.txt" "$WORK/fit-array/slurm/finish.out" >&2
        stage "FAIL: the fits' summaries differ (outputs in $WORK)"
        exit 1
    fi
}

for s in $STAGES; do
    case "$s" in
        sweep) sweep_stage ;;
        fit) fit_stage ;;
        *) echo "selftest: unknown stage $s (sweep, fit)" >&2; exit 2 ;;
    esac
done
[ -n "${KEEP:-}" ] || rm -rf "$WORK"
