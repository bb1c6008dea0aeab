#!/bin/bash
# A Slurm job array running one cotransport sweep in 16 shards (see README, "On a cluster").
# Submit with `sbatch examples/slurm_sweep.sh`; when every task is done, join the parts:
#   cotransport merge results/shard_* --out results/all --plots
#SBATCH --job-name=cotransport-sweep
#SBATCH --array=1-16
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
# Each array task runs one shard of the grid into its own directory; rerunning a failed
# task with the same command resumes it.
set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT}
I=${SLURM_ARRAY_TASK_ID}
cotransport sweep --scene scenes/paper_point_mass.ron \
    --set robots=2:40 --set 'k=log(0.05,1,8)' --set max_force=0.05,0.1,0.2 \
    --steps 30000 --threads "${SLURM_CPUS_PER_TASK}" \
    --shard "${I}/${N}" --out "results/shard_${I}" --resume --quiet
