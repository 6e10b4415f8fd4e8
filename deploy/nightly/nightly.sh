#!/usr/bin/env bash
# One night of the benchmarks: each pipeline records its night in benchmarks/*.jsonl (kept from
# night to night, beside pipelines/) and exits 3 when a metric regressed. Called by the cron
# line, the systemd service and the CI workflow in this folder; runs from any directory.
#
#   deploy/nightly/nightly.sh [BENCHMARK...]      # default: faust smal keypoints
#
# Environment:
#   NEUROMORPH      the binary (default: target/release/neuromorph of this checkout)
#   RUNS            folder of the run folders, kept between nights for the geodesic and
#                   eigenpair caches (default: out/ of this checkout)
#   FAUST_CKPT      checkpoint for FAUST_r (default: out/faust_cpu/train/ckpt_last.safetensors)
#   SMAL_CKPT       checkpoint for SMAL_r (default: out/smal_cpu/train/ckpt_last.safetensors)
#   FORCE           0 (default): reuse what tonight's binary already computed (stage cache keys,
#                   and the geodesic and eigenpair caches, hold the binary's code identity: a
#                   rebuilt binary recomputes everything but train by itself). 1: pass --force.
# Exit: 0 all fine, 3 some benchmark regressed, anything else: a benchmark failed to run.
set -u
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${NEUROMORPH:-$repo/target/release/neuromorph}"
runs="${RUNS:-$repo/out}"
faust_ckpt="${FAUST_CKPT:-$repo/out/faust_cpu/train/ckpt_last.safetensors}"
smal_ckpt="${SMAL_CKPT:-$repo/out/smal_cpu/train/ckpt_last.safetensors}"
force=()
[ "${FORCE:-0}" = 1 ] && force=(--force)
[ $# -gt 0 ] || set -- faust smal keypoints

status=0
for b in "$@"; do
  case "$b" in
    faust) ckpt="$faust_ckpt" ;;
    smal | keypoints) ckpt="$smal_ckpt" ;;
    *) echo "unknown benchmark $b (faust, smal, keypoints)" >&2; exit 2 ;;
  esac
  "$bin" run "$repo/pipelines/nightly_$b.toml" --out "$runs/nightly_$b" \
    --skip train --set "match.checkpoint=$ckpt" --fail-on-regression "${force[@]}"
  rc=$?
  echo "nightly_$b: exit $rc" >&2
  if [ $rc -eq 3 ] && [ $status -eq 0 ]; then status=3; fi
  if [ $rc -ne 0 ] && [ $rc -ne 3 ]; then status=$rc; fi
done
exit $status
