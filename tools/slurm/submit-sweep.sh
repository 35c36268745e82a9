#!/usr/bin/env bash
# Submits a mefsim sweep to Slurm: a job array with one task per point, at most LIMIT running
# at once, and a merge job that runs after the whole array (afterany). Prints both job ids.
#
#   tools/slurm/submit-sweep.sh SWEEP.toml OUT [LIMIT] [extra sbatch options...]
#   e.g. tools/slurm/submit-sweep.sh sweeps/fig2c.toml out/fig2c 32 --partition=short --time=00:30:00
#
# MEFSIM names the binary (default: mefsim on PATH). Resubmitting after a preemption or a
# timeout reruns only the points without a result.
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,10p' "$0" >&2
    exit 2
fi
SWEEP="$1"
OUT="$2"
LIMIT="${3:-16}"
shift $(( $# < 3 ? $# : 3 ))
MEFSIM="${MEFSIM:-mefsim}"
HERE="$(cd "$(dirname "$0")" && pwd)"
POINTS=$("$MEFSIM" sweep "$SWEEP" --list | tail -n +2 | wc -l)
mkdir -p "$OUT/slurm"
export MEFSIM
ARRAY=$(sbatch --parsable --export=ALL --array="0-$((POINTS - 1))%$LIMIT" \
    --output="$OUT/slurm/point-%a.out" "$@" "$HERE/sweep.sbatch" "$SWEEP" "$OUT")
ARRAY="${ARRAY%%;*}"
MERGE=$(sbatch --parsable --export=ALL --dependency="afterany:$ARRAY" \
    --output="$OUT/slurm/merge.out" "$@" "$HERE/merge.sbatch" "$SWEEP" "$OUT")
echo "array job $ARRAY ($POINTS points, at most $LIMIT at once), merge job ${MERGE%%;*}"
