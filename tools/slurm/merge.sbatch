#!/usr/bin/env bash
# Merges a mefsim sweep's results into OUT/sweep.csv and OUT/sweep.png. Submitted by
# submit-sweep.sh with --dependency=afterany:<array job>, so it runs when every task has ended,
# whether it succeeded or not (points that did not finish are listed as missing).
#SBATCH --job-name=mefsim-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%j-merge.out
set -euo pipefail
SWEEP="$1"
OUT="$2"
MEFSIM="${MEFSIM:-mefsim}"
exec "$MEFSIM" sweep "$SWEEP" --out "$OUT" --merge
