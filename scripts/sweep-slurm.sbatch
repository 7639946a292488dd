#!/usr/bin/env bash
# A piezo-sweep run as a Slurm job array: task I of N runs shard I/N into $OUT/shard-I.
# Submit the array, then a merge job that starts when every task succeeded:
#
#   jid=$(sbatch --parsable --array=1-8 scripts/sweep-slurm.sbatch \
#           montecarlo configs/default.json --samples 100000 --dist 'm=normal(0.8kg,5%)' --seed 7)
#   sbatch --dependency=afterok:$jid --wrap "build/bin/piezo-sweep merge out/sweep-slurm/shard-* --out out/sweep"
#
# Every argument is passed to piezo-sweep; OUT (default out/sweep-slurm) and PIEZO_SWEEP (default
# build/bin/piezo-sweep) may be set in the environment (sbatch --export=ALL,OUT=...). The shards are
# deterministic slices, so the merged folder is byte for byte what one unsharded run writes.
#SBATCH --job-name=piezo-sweep
#SBATCH --output=slurm-%A_%a.out
#SBATCH --cpus-per-task=2
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?submit with sbatch --array=1-N}"
: "${SLURM_ARRAY_TASK_COUNT:?submit with sbatch --array=1-N}"
out=${OUT:-out/sweep-slurm}
bin=${PIEZO_SWEEP:-build/bin/piezo-sweep}
exec "$bin" "$@" --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --out "$out/shard-$SLURM_ARRAY_TASK_ID"
