#!/usr/bin/env bash
# One point of a mefsim sweep per task of a Slurm job array. Submitted by submit-sweep.sh,
# which sets the array (--array=0-<points-1>%<limit>) and the merge job after it; by hand:
#   sbatch --array=0-440%16 tools/slurm/sweep.sbatch sweeps/fig2c.toml out/fig2c
# A task whose point already has a result exits at once (a resubmitted array redoes only what
# is missing); an interrupted point continues from its checkpoint.
#SBATCH --job-name=mefsim-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail
SWEEP="$1"
OUT="$2"
MEFSIM="${MEFSIM:-mefsim}"
: "${SLURM_ARRAY_TASK_ID:?submit as a job array: sbatch --array=0-N ...}"
exec "$MEFSIM" sweep "$SWEEP" --out "$OUT" --point "$SLURM_ARRAY_TASK_ID" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}"
