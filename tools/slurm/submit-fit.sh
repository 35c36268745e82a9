#!/usr/bin/env bash
# Submits a mefsim fit to Slurm: a job array of SHARDS tasks, each evaluating its share of the
# coarse grid (`--shard slurm`: task i runs the grid points whose index mod SHARDS is i), and a
# finishing job that runs after the whole array (afterany): it evaluates any grid point still
# missing, runs Nelder-Mead, the uncertainty and the fitted run, and writes the outputs. Prints
# both job ids.
#
#   tools/slurm/submit-fit.sh FIT.toml OUT [SHARDS] [extra sbatch options...]
#   e.g. tools/slurm/submit-fit.sh fits/synthetic-optical-map.toml out/fit 25 --time=00:30:00
#
# SHARDS (default 8) is best at most the number of grid points: a task beyond them has nothing
# to do. MEFSIM names the binary (default: mefsim on PATH); FIT_OPTIONS adds options to every
# call, e.g. FIT_OPTIONS=--quick (the same for the shards and the finishing job). Resubmitting
# reruns nothing that is cached in OUT/evaluations.
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,14p' "$0" >&2
    exit 2
fi
FIT="$1"
OUT="$2"
SHARDS="${3:-8}"
shift $(( $# < 3 ? $# : 3 ))
MEFSIM="${MEFSIM:-mefsim}"
HERE="$(cd "$(dirname "$0")" && pwd)"
mkdir -p "$OUT/slurm"
export MEFSIM FIT_OPTIONS="${FIT_OPTIONS:-}"
ARRAY=$(sbatch --parsable --export=ALL --array="0-$((SHARDS - 1))" \
    --output="$OUT/slurm/shard-%a.out" "$@" "$HERE/fit-shard.sbatch" "$FIT" "$OUT")
ARRAY="${ARRAY%%;*}"
FINISH=$(sbatch --parsable --export=ALL --dependency="afterany:$ARRAY" \
    --output="$OUT/slurm/finish.out" "$@" "$HERE/fit-finish.sbatch" "$FIT" "$OUT")
echo "array job $ARRAY ($SHARDS shards of the grid), finishing job ${FINISH%%;*}"
