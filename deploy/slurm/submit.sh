#!/usr/bin/env bash
# Runs one per-item stage (default: augment) on Slurm: a job array of SHARDS shards, then the merge
# job, which starts only when every shard succeeded (--dependency=afterok).
#
#   deploy/slurm/submit.sh PIPELINE RUN_DIR [SHARDS] [--wait]
#
# Prints "array job: ID" and "merge job: ID". With --wait it blocks until the merge has ended and
# the array has left the queue, and exits with the merge's status: 0 when it completed, its exit
# code when it failed, 1 when it never ran (a shard failed, so the dependency could not be met).
#
# Environment: STAGE (augment), NEUROMORPH_BIN (neuromorph), RAYON_NUM_THREADS, CPUS_PER_TASK (1),
# LOG_DIR (RUN_DIR/slurm-logs); everything exported reaches the jobs (--export=ALL). Partition,
# account, time limit etc. come from sbatch's own variables (SBATCH_PARTITION, SBATCH_ACCOUNT,
# SBATCH_TIMELIMIT, ...). RUN_DIR must be on a filesystem every node sees.
set -euo pipefail

usage() { echo "usage: $0 PIPELINE RUN_DIR [SHARDS] [--wait]" >&2; exit 2; }
WAIT=0
ARGS=()
for a in "$@"; do
  case "$a" in
    --wait) WAIT=1 ;;
    -h | --help) usage ;;
    *) ARGS+=("$a") ;;
  esac
done
((${#ARGS[@]} >= 2 && ${#ARGS[@]} <= 3)) || usage
SHARDS=${ARGS[2]:-4}
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || { echo "SHARDS must be a positive integer, got '$SHARDS'" >&2; exit 2; }

HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
# Absolute paths: the jobs may start in another directory (or on another node).
export PIPELINE RUN_DIR
PIPELINE=$(realpath "${ARGS[0]}")
RUN_DIR=$(realpath -m "${ARGS[1]}")
export STAGE=${STAGE:-augment}
export NEUROMORPH_BIN=${NEUROMORPH_BIN:-neuromorph}
CPUS_PER_TASK=${CPUS_PER_TASK:-1}
# One thread count for the shards and the merge (which may redo items): same count, same bytes.
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-$CPUS_PER_TASK}
LOG_DIR=${LOG_DIR:-$RUN_DIR/slurm-logs}
mkdir -p "$RUN_DIR" "$LOG_DIR"

common=(--parsable --export=ALL --cpus-per-task="$CPUS_PER_TASK")
array_id=$(sbatch "${common[@]}" --array="0-$((SHARDS - 1))" \
  --job-name="neuromorph-$STAGE" --output="$LOG_DIR/%x-%A_%a.out" "$HERE/augment.sbatch")
array_id=${array_id%%;*} # --parsable prints "id" or "id;cluster"
echo "array job: $array_id ($SHARDS shards of $STAGE, RAYON_NUM_THREADS=$RAYON_NUM_THREADS, logs in $LOG_DIR)"

# --kill-on-invalid-dep: when a shard fails the merge is cancelled instead of pending forever.
merge=(sbatch "${common[@]}" --dependency="afterok:$array_id" --kill-on-invalid-dep=yes
  --job-name="neuromorph-$STAGE-merge" --output="$LOG_DIR/%x-%j.out")
if ((WAIT == 0)); then
  merge_id=$("${merge[@]}" "$HERE/merge.sbatch")
  echo "merge job: ${merge_id%%;*}"
  exit 0
fi

# sbatch --wait prints the id at submission and exits when the job ends; run it in the background
# so that the id is shown while waiting.
out=$(mktemp)
trap 'rm -f "$out"' EXIT
"${merge[@]}" --wait "$HERE/merge.sbatch" >"$out" & # options before the script: later words are its args
waiter=$!
until [ -s "$out" ] || ! kill -0 "$waiter" 2>/dev/null; do sleep 0.2; done
merge_id=$(head -n1 "$out")
merge_id=${merge_id%%;*}
echo "merge job: ${merge_id:-?} (waiting)"
rc=0
wait "$waiter" || rc=$?
[ -n "$merge_id" ] || { echo "merge submission failed" >&2; exit 1; }

# A merge cancelled because a shard failed makes `sbatch --wait` exit 0: judge by the job state.
# The shards may still be running then; wait for them to leave the queue too.
while [ -n "$(squeue -h -j "$array_id" -o %i 2>/dev/null)" ]; do sleep 1; done
state=$(scontrol show job "$merge_id" -o 2>/dev/null | grep -o 'JobState=[A-Z_]*' | cut -d= -f2 || true)
# One line per shard: its state and exit code (kept by slurmctld for MinJobAge, 300 s by default).
scontrol show job "$array_id" -o 2>/dev/null | awk '{
  delete f; for (i = 1; i <= NF; i++) { n = index($i, "="); f[substr($i, 1, n - 1)] = substr($i, n + 1) }
  print "  shard " f["ArrayTaskId"] " (job " f["JobId"] "): " f["JobState"] ", exit " f["ExitCode"] }' || true
echo "merge job $merge_id: ${state:-unknown state}, exit $rc"
if [ "$state" = COMPLETED ]; then exit "$rc"; fi
((rc != 0)) || rc=1
exit "$rc"
