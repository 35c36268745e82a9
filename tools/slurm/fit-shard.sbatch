#!/usr/bin/env bash
# One shard of a mefsim fit's coarse grid per task of a Slurm job array: task i of an array of n
# runs the grid points whose index mod n is i, --jobs (the task's CPUs) at a time.
# Submitted by submit-fit.sh, which sets the array and the finishing job after it; by hand:
#   sbatch --array=0-7 tools/slurm/fit-shard.sbatch fits/synthetic-optical-map.toml out/fit
# Evaluations already cached in OUT/evaluations are not run again.
#SBATCH --job-name=mefsim-fit-shard
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
FIT="$1"
OUT="$2"
MEFSIM="${MEFSIM:-mefsim}"
: "${SLURM_ARRAY_TASK_ID:?submit as a job array: sbatch --array=0-N ...}"
# FIT_OPTIONS is split into words on purpose (e.g. "--quick").
# shellcheck disable=SC2086
exec "$MEFSIM" fit "$FIT" --out "$OUT" --shard slurm --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    ${FIT_OPTIONS:-}
