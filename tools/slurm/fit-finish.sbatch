#!/usr/bin/env bash
# Finishes a mefsim fit whose grid the array of fit-shard.sbatch evaluated: the grid points still
# missing (a shard that failed or was cancelled), then Nelder-Mead (one evaluation at a time),
# the uncertainty (2 per parameter, --jobs at a time) and the fitted run; writes summary.json,
# report.md and the pictures into OUT. Submitted by submit-fit.sh with
# --dependency=afterany:<array job>, so it runs when every task has ended, succeeded or not.
#SBATCH --job-name=mefsim-fit-finish
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%j-finish.out
set -euo pipefail
FIT="$1"
OUT="$2"
MEFSIM="${MEFSIM:-mefsim}"
# FIT_OPTIONS is split into words on purpose (e.g. "--quick").
# shellcheck disable=SC2086
exec "$MEFSIM" fit "$FIT" --out "$OUT" --jobs "${SLURM_CPUS_PER_TASK:-2}" ${FIT_OPTIONS:-}
