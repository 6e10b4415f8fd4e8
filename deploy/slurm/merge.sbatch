#!/usr/bin/env bash
# The merge after augment.sbatch's array: the same stage without --shard. It reuses every item
# the shards finished, redoes any that is missing (so a lost shard costs time, not correctness),
# and writes the stage's combined files (e.g. augment/poses.csv). Exit 0 on success, 1 when some
# items failed. submit.sh queues it with --dependency=afterok:<array job id>.
# Same environment as augment.sbatch (PIPELINE, RUN_DIR, STAGE, NEUROMORPH_BIN, RAYON_NUM_THREADS);
# keep RAYON_NUM_THREADS equal to the shards' so that redone items have the same bytes.
#SBATCH --job-name=neuromorph-merge
#SBATCH --cpus-per-task=1
#SBATCH --ntasks=1
set -euo pipefail

: "${PIPELINE:?set PIPELINE to the pipeline TOML}"
: "${RUN_DIR:?set RUN_DIR to the run folder}"
NEUROMORPH_BIN=${NEUROMORPH_BIN:-neuromorph}
STAGE=${STAGE:-augment}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-${SLURM_CPUS_PER_TASK:-1}}

echo "$(date -u +%FT%TZ) ${SLURM_JOB_ID:-?} on $(hostname): $STAGE merge, RAYON_NUM_THREADS=$RAYON_NUM_THREADS" >&2
exec "$NEUROMORPH_BIN" run "$PIPELINE" --out "$RUN_DIR" --only "$STAGE"
