#!/bin/bash
# A Slurm job array that reconstructs a project with acinonyx, one shard per array task (docs/batch.md).
# Submit with `sbatch docs/batch.sbatch`; resubmitting reruns only the trials that are not done.
#SBATCH --job-name=acinonyx
#SBATCH --array=1-16
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=02:00:00
#SBATCH --output=logs/acinonyx-%A_%a.out

set -euo pipefail
export RAYON_NUM_THREADS=$SLURM_CPUS_PER_TASK
acinonyx batch /data/project --out /data/results \
    --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
    --fps 120 --skeleton cheetah-24
