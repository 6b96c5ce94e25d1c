#!/usr/bin/env bash
# The envelope campaign (envelope.toml, 15 runs) as a Slurm job array of 3 shards, then one merge
# that waits for them. From the repository root (built: cargo build --release -p nav-node -p
# sim-feeder), on a login node:
#
#   deploy/campaigns/slurm-envelope.sh            # submits the array and the merge
#   cat runs/envelope/merged.out                  # the summary; runs/envelope/merged/report.html
#
# Each array task runs `sim-feeder hil --shard auto`: the index from SLURM_ARRAY_TASK_ID (counted
# from SLURM_ARRAY_TASK_MIN), the count from SLURM_ARRAY_TASK_COUNT, both set by Slurm.
#
# What to adapt:
# - SHARDS (and so --array): the number of shards, at most the campaign's runs.
# - partition, time and CPUs: the node wants 2 CPUs per task to keep its latency; latency
#   criteria (max_p99_us, max_deadline_misses) depend on the CPU it gets.
# - RESULTS: a folder every compute node and the merge see (a shared file system).
# - /dev/shm: iceoryx2 keeps frames in shared memory; a node's /dev/shm must have about 1 GiB.
# A shard that completed with a failed criterion exits 2; the task counts it as done (its
# evidence is written) and the merge gives the verdict: exit 0 pass, 2 a failed criterion, 1 a
# run that could not complete or a shard missing (named).
set -euo pipefail
cd "$(dirname "$0")/../.."
SHARDS=${SHARDS:-3}
RESULTS=${RESULTS:-runs/envelope}
CAMPAIGN=deploy/campaigns/envelope.toml
mkdir -p "$RESULTS"
array=$(sbatch --parsable --job-name=nav-hil-envelope --array=0-$((SHARDS - 1)) \
  --cpus-per-task=2 --time=00:30:00 --output="$RESULTS/shard-%a.out" \
  --wrap "target/release/sim-feeder --quiet hil --campaign $CAMPAIGN --shard auto \
          --out $RESULTS/shard-\$SLURM_ARRAY_TASK_ID || [ \$? -eq 2 ]")
shards=$(for i in $(seq 0 $((SHARDS - 1))); do printf '%s ' "$RESULTS/shard-$i"; done)
merge=$(sbatch --parsable --job-name=nav-hil-envelope-merge --dependency=afterany:"$array" \
  --time=00:05:00 --output="$RESULTS/merged.out" \
  --wrap "target/release/sim-feeder hil merge --out $RESULTS/merged $shards")
echo "slurm: shards array job $array, merge job $merge (after the array); results in $RESULTS"
