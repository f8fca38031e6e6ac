#!/usr/bin/env bash
# attmc campaign as a Slurm job array: one shard per array task (docs/cluster.md).
#   sbatch docs/cluster/attmc-array.sbatch
# then, when every task has finished:
#   attmc merge "$ATTMC_OUT"/shard-* --out "$ATTMC_OUT/merged"
#SBATCH --job-name=attmc
#SBATCH --array=0-15
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --gpus-per-task=1
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=attmc-%A_%a.log
set -euo pipefail
export ATTMC_SHARDS=16                 # = the array size above
export ATTMC_RUNS=1000000
export ATTMC_OUT="${SCRATCH:-$HOME}/attmc-campaign"
export ATTMC_ARGS="--scenario thesis-case1 --seed 7 --backend gpu --precision f64 --trace-runs 0 --quiet"
export ATTMC="${ATTMC:-attmc}"
srun bash "${SLURM_SUBMIT_DIR:-.}/docs/cluster/attmc-shard.sh"
