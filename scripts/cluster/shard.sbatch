#!/usr/bin/env bash
# One shard of an edgegrasp evaluation as a Slurm array task (one task, 2 CPUs).
# Submitted by scripts/cluster/slurm-submit; by hand:
#   sbatch --array=0-$((N-1)) scripts/cluster/shard.sbatch SUITE RUNS_DIR
# Task K writes RUNS_DIR/shard_K, the scenes with index = K mod N.
#SBATCH --job-name=edgegrasp-shard
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=2
set -euo pipefail
suite=$1
runs=$2
n=${SLURM_ARRAY_TASK_COUNT:?submit this script as a job array}
exec "${EDGEGRASP:-edgegrasp}" eval --suite "$suite" --out "$runs/shard_${SLURM_ARRAY_TASK_ID}" \
  --shard "auto/$n" --jobs "${SLURM_CPUS_PER_TASK:-2}"
