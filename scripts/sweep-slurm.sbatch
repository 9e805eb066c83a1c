#!/bin/bash
# A servo-sim sweep as a Slurm job array: task I of N runs every N-th case from I
# (`servo-sim sweep --shard I/N`) on the cores Slurm gives it, into its own directory; a
# dependent job merges the shards into what one run on one machine would have written.
#
#   sbatch --array=0-15 scripts/sweep-slurm.sbatch host-sim/sweeps/tolerance.toml out/tolerance
#   # once the array is done (or submit it with --dependency=afterok:<array job id>):
#   servo-sim merge out/tolerance.shard-* --out out/tolerance
#
# Any batch engine that can start N copies of one command with an index does the same: run
# `servo-sim sweep SWEEP --shard $INDEX/$COUNT --out DIR.shard-$INDEX` N times, then merge.
#
#SBATCH --job-name=servo-sweep
#SBATCH --cpus-per-task=8
#SBATCH --time=01:00:00
#SBATCH --output=servo-sweep-%A_%a.log
set -euo pipefail

sweep=${1:?usage: sbatch --array=0-(N-1) $0 SWEEP.toml OUT_PREFIX}
out=${2:?usage: sbatch --array=0-(N-1) $0 SWEEP.toml OUT_PREFIX}
# the shard from the task's place in the array, whatever the array's first index
id=${SLURM_ARRAY_TASK_ID:?run under sbatch --array}
count=${SLURM_ARRAY_TASK_COUNT:?run under sbatch --array}
min=${SLURM_ARRAY_TASK_MIN:-0}
if [ "${SLURM_ARRAY_TASK_STEP:-1}" != 1 ]; then
    echo "sweep-slurm: an array with a step (${SLURM_ARRAY_TASK_STEP}) does not make shards; use --array=A-B" >&2
    exit 2
fi
index=$((id - min))
# $SERVO_SIM, else servo-sim from PATH, else the workspace's release build
sim=${SERVO_SIM:-$(command -v servo-sim || echo target/release/servo-sim)}

exec "$sim" sweep "$sweep" --shard "$index/$count" --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$out.shard-$index" --quiet
