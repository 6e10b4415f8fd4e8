#!/usr/bin/env bash
# One shard of a per-item pipeline stage (default: augment) per job-array task.
# Submit with deploy/slurm/submit.sh, or by hand:
#   PIPELINE=pipelines/x.toml RUN_DIR=/shared/runs/x sbatch --export=ALL --array=0-7 augment.sbatch
# Task K of N runs the items with index % N == K and writes RUN_DIR/manifest.shard-K-of-N.json;
# the shards share RUN_DIR (per-item ledger, atomic writes), so they may run at the same time.
# The dependent merge.sbatch then writes the stage's combined files.
#
# Environment (exported to the job by --export=ALL):
#   PIPELINE          pipeline TOML (required; absolute, or relative to the submit directory)
#   RUN_DIR           run folder shared by all tasks (required; on a cluster: a shared filesystem)
#   STAGE             stage to shard (default augment)
#   NEUROMORPH_BIN    the binary (default: neuromorph on PATH)
#   SHARD_COUNT       N (default SLURM_ARRAY_TASK_COUNT); set it when re-submitting only some
#                     task ids, e.g. --array=2,5 of an 8-shard run, so K/N keeps its meaning
#   RAYON_NUM_THREADS threads per task (default SLURM_CPUS_PER_TASK, else 1). Results are
#                     deterministic only for a fixed thread count: use the same value for every
#                     task, the merge and any reference run.
#SBATCH --job-name=neuromorph-augment
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail

: "${PIPELINE:?set PIPELINE to the pipeline TOML}"
: "${RUN_DIR:?set RUN_DIR to the run folder}"
: "${SLURM_ARRAY_TASK_ID:?submit as a job array (sbatch --array=0-N-1)}"
NEUROMORPH_BIN=${NEUROMORPH_BIN:-neuromorph}
STAGE=${STAGE:-augment}
K=$SLURM_ARRAY_TASK_ID
N=${SHARD_COUNT:-${SLURM_ARRAY_TASK_COUNT:?}}
((K < N)) || { echo "shard $K is not below the shard count $N (set SHARD_COUNT)" >&2; exit 2; }
# Without this, each task would start one rayon thread per core of the whole node, oversubscribing
# it when several tasks share a node, and the thread count (hence the bytes) would vary by node.
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-${SLURM_CPUS_PER_TASK:-1}}

echo "$(date -u +%FT%TZ) ${SLURM_JOB_ID:-?} on $(hostname): $STAGE shard $K/$N, RAYON_NUM_THREADS=$RAYON_NUM_THREADS" >&2
exec "$NEUROMORPH_BIN" run "$PIPELINE" --out "$RUN_DIR" --only "$STAGE" --shard "$K/$N"
