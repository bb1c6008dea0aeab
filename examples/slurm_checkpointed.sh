#!/bin/bash
# A long single run on a pre-emptible Slurm partition, checkpointed and requeued until it
# completes (see docs/checkpoints.md). Submit with `sbatch examples/slurm_checkpointed.sh`.
#
# --signal=TERM@120 has Slurm send SIGTERM to the job step (cotransport, under srun) 120 s
# before the time limit: cotransport stops at a step boundary, writes a checkpoint at that
# step, commits its files as "interrupted" with "resumable": true and exits 143, and this
# script requeues the job. A pre-emption sends SIGTERM too when the partition's PreemptMode
# is REQUEUE with a GraceTime (Slurm then requeues the job itself); a job killed outright
# (SIGKILL after the grace time, a node lost) resumes from its last periodic checkpoint.
# The requeued job finds DIR/checkpoint/state.cbor and resumes; a completed run is not
# started again.
#SBATCH --job-name=cotransport-long
#SBATCH --partition=preemptible
#SBATCH --time=04:00:00
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --signal=TERM@120
set -uo pipefail
OUT=runs/long
SCENE=scenes/pheeno_50.ron
if grep -q '"status": "complete"' "$OUT/summary.json" 2>/dev/null; then
    echo "$OUT is complete"
    exit 0
fi
if [ -f "$OUT/checkpoint/state.cbor" ]; then
    srun cotransport resume "$OUT" --quiet &
else
    # A checkpoint every 60 s of simulated time (a few seconds of wall-clock time here).
    srun cotransport --scene "$SCENE" --steps 10000000 --out "$OUT" --checkpoint-every 60 --quiet &
fi
child=$!
# A SIGTERM sent to the whole job (scancel, a pre-emption) reaches cotransport from Slurm
# itself: this shell only waits on (the trap keeps it alive, and interrupts `wait`).
trap 'echo "SIGTERM: cotransport checkpoints and stops"' TERM
# (`wait` returns early when the trap runs; the last `wait` gives the child's own status.)
while kill -0 "$child" 2>/dev/null; do
    wait "$child"
done
wait "$child"
code=$?
case $code in
    0) exit 0 ;;
    130 | 143) scontrol requeue "$SLURM_JOB_ID" || true; exit 0 ;;
    *) exit "$code" ;;
esac
