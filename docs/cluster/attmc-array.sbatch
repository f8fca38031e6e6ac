#!/usr/bin/env bash
# attmc campaign as a Slurm job array: one shard per array task (docs/cluster.md).
#   sbatch docs/cluster/attmc-array.sbatch
# from the repository's root. The ATTMC_* settings below may come from sbatch's environment
# instead, and options on sbatch's command line override the #SBATCH lines (docs/cluster.md).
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
# The campaign, unless sbatch's environment says otherwise.
export ATTMC_SHARDS="${ATTMC_SHARDS:-16}"   # = the array size above (or sbatch --array=0-<n-1>)
export ATTMC_RUNS="${ATTMC_RUNS:-1000000}"
export ATTMC_OUT="${ATTMC_OUT:-${SCRATCH:-$HOME}/attmc-campaign}"
export ATTMC_ARGS="${ATTMC_ARGS:---scenario thesis-case1 --seed 7 --backend gpu --precision f64 --trace-runs= --quiet}"
export ATTMC="${ATTMC:-attmc}"
srun bash "${SLURM_SUBMIT_DIR:-.}/docs/cluster/attmc-shard.sh"
