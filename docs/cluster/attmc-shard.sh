#!/usr/bin/env bash
# One shard of an attmc campaign on a cluster (docs/cluster.md). The shard index comes from
# Slurm (SLURM_ARRAY_TASK_ID, a job array) or Kubernetes (JOB_COMPLETION_INDEX, an Indexed Job).
#   ATTMC_SHARDS  number of shards (the array size / the Job's completions)
#   ATTMC_RUNS    runs of the whole campaign
#   ATTMC_OUT     shared directory; shard i writes ATTMC_OUT/shard-i
#   ATTMC_ARGS    further `attmc run` options, the same for every shard (scenario, seed, ...)
#   ATTMC         the attmc binary (default: attmc on PATH)
# A task that was preempted or killed leaves a checkpoint; running it again resumes it.
set -euo pipefail
i="${SLURM_ARRAY_TASK_ID:-${JOB_COMPLETION_INDEX:-}}"
if [ -z "$i" ]; then
  echo "attmc-shard.sh: neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set" >&2
  exit 2
fi
n="${ATTMC_SHARDS:?set ATTMC_SHARDS to the number of shards}"
runs="${ATTMC_RUNS:?set ATTMC_RUNS to the runs of the whole campaign}"
out="${ATTMC_OUT:?set ATTMC_OUT to the shared output directory}/shard-$i"
attmc="${ATTMC:-attmc}"
# shellcheck disable=SC2086 # ATTMC_ARGS is a list of options
if [ -d "$out/.attmc-partial" ]; then
  exec "$attmc" run --resume "$out" --runs "$runs" --shard "$i/$n" ${ATTMC_ARGS:-}
fi
if [ -f "$out/campaign.json" ]; then
  echo "attmc-shard.sh: shard $i/$n is already done ($out)"
  exit 0
fi
exec "$attmc" run --runs "$runs" --shard "$i/$n" --out "$out" ${ATTMC_ARGS:-}
