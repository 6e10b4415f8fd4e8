#!/usr/bin/env bash
# The one-shot GPU check: parity of the CUDA build with the CPU, training-step times beside the
# official code's, the paper preset's training rate and the peak GPU memory, printed as one table.
# Sized for 8 minutes on one H100 (most of it the 2-minute training and the official timings; not
# yet run on a GPU: docs/gpu.md).
#
#   scripts/build-cuda.sh                       # here: the CUDA build (no GPU needed)
#   scripts/device-check.sh --prepare           # here: packs .device-check/ (git-ignored, ~30 MB)
#   scripts/device-check.sh                     # on the GPU machine, from the repo root
#
# --prepare copies what the GPU machine lacks into .device-check/: the two CUDA binaries
# (stripped), the parity fixture pair, 16 FAUST_r meshes and, when OFFICIAL_DIR names an
# unmodified checkout of github.com/facebookresearch/neuromorph, that code (for its GPU timing;
# it is never committed here). SHARED_DIR (default ../shared) is the shared data folder.
#
# On the GPU machine the CUDA libraries come from its Python's nvidia-* wheels (torch ships
# them) or /usr/local/cuda; the driver is the machine's. CHECK_DEVICE=cpu rehearses the whole
# script on a CPU-only machine (pack a CPU build with CUDA_BIN_DIR=target/release): the "GPU"
# side is then the portable path (NEUROMORPH_PORTABLE_OPS=1), the candle-op composition a GPU runs.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
PACK=.device-check

if [ "${1:-}" = "--prepare" ]; then
  SHARED=${SHARED_DIR:-../shared}
  BIN=${CUDA_BIN_DIR:-target/cuda/release}
  rm -rf "$PACK" && mkdir -p "$PACK/bin" "$PACK/shared/fixtures/parity" "$PACK/faust"
  for b in neuromorph examples/train_step; do
    [ -x "$BIN/$b" ] || { echo "device-check: no $BIN/$b (run scripts/build-cuda.sh)" >&2; exit 1; }
    # Stripped and xz-compressed: the CUDA build's embedded PTX makes each binary ~65 MB, ~9 MB packed.
    strip -o "$PACK/bin/$(basename "$b")" "$BIN/$b"
    xz -T2 -6 "$PACK/bin/$(basename "$b")"
  done
  python3 - "$SHARED/fixtures/parity/faust_000_001_n500.safetensors" "$PACK/weights.safetensors" <<'EOF'
import json, struct, sys
# The fixture's weights.* tensors under their official names, without numpy or torch.
src, dst = sys.argv[1], sys.argv[2]
raw = open(src, "rb").read()
n = struct.unpack("<Q", raw[:8])[0]
head = json.loads(raw[8:8 + n]); body = raw[8 + n:]
out, blobs, off = {}, [], 0
for k, v in sorted(head.items()):
    if not k.startswith("weights."):
        continue
    a, b = v["data_offsets"]
    out[k[len("weights."):]] = {"dtype": v["dtype"], "shape": v["shape"], "data_offsets": [off, off + b - a]}
    blobs.append(body[a:b]); off += b - a
h = json.dumps(out).encode()
h += b" " * (-len(h) % 8)
open(dst, "wb").write(struct.pack("<Q", len(h)) + h + b"".join(blobs))
EOF
  for f in faust_000_n500.off faust_001_n500.off \
    faust_000_001_n1000_n2000_inputs.safetensors faust_000_n1000.off faust_001_n1000.off \
    faust_000_n2000.off faust_001_n2000.off; do
    cp "$SHARED/fixtures/parity/$f" "$PACK/shared/fixtures/parity/"
  done
  cp "$SHARED/fixtures/baseline_official_cpu.json" "$PACK/shared/fixtures/"
  ls "$SHARED/data/faust_r/shapes"/*.off | sort | head -16 | xargs -I{} cp {} "$PACK/faust/"
  if [ -n "${OFFICIAL_DIR:-}" ]; then
    mkdir -p "$PACK/official"
    (cd "$OFFICIAL_DIR" && tar -c --exclude=figures --exclude=.git .) | tar -x -C "$PACK/official"
  fi
  du -sh "$PACK"
  exit 0
fi

DEVICE=${CHECK_DEVICE:-cuda}
# Smaller settings for a rehearsal on a CPU (CHECK_DEVICE=cpu); the defaults are the check's.
RUNS=${CHECK_RUNS:-5}
WARMUPS=${CHECK_WARMUPS:-2}
SHAPES=${CHECK_SHAPES:-16}
WORK=${CHECK_WORK:-$(mktemp -d)}
OUTDIR=${OUT:-$WORK}
SHARED=$PACK/shared
BIN=$WORK/bin
mkdir -p "$BIN"
for b in neuromorph train_step; do
  [ -f "$PACK/bin/$b.xz" ] || { echo "device-check: no $PACK/bin/$b.xz (scripts/device-check.sh --prepare)" >&2; exit 1; }
  python3 -c 'import lzma, shutil, sys; shutil.copyfileobj(lzma.open(sys.argv[1]), open(sys.argv[2], "wb"))' \
    "$PACK/bin/$b.xz" "$BIN/$b"
  chmod +x "$BIN/$b"
done
log() { echo "[$(date +%T)] $*" >&2; }
ROWS=()
row() { ROWS+=("$(printf '| %s | %s | %s |' "$1" "$2" "$3")"); }

if [ "$DEVICE" = cpu ]; then
  # Rehearsal: "GPU" runs are the portable path on the CPU.
  gpu_env=(env NEUROMORPH_PORTABLE_OPS=1)
  gpu_dev=cpu
else
  gpu_env=(env)
  gpu_dev=$DEVICE
  LIBS=$(python3 - <<'EOF' 2>/dev/null || true
import glob, importlib.util, os
dirs = set()
spec = importlib.util.find_spec("nvidia")
for root in (spec.submodule_search_locations if spec else []):
    for f in glob.glob(os.path.join(root, "**", "lib*.so*"), recursive=True):
        dirs.add(os.path.dirname(f))
print(":".join(sorted(dirs)))
EOF
)
  for d in /usr/local/cuda/lib64 /usr/local/nvidia/lib64; do [ -d "$d" ] && LIBS=$LIBS:$d; done
  export LD_LIBRARY_PATH=$LIBS${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}
  if ldd "$BIN/neuromorph" | grep -q "not found"; then
    echo "device-check: libraries not found:" >&2; ldd "$BIN/neuromorph" | grep "not found" >&2; exit 1
  fi
  nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | sed 's/^/gpu: /' >&2
fi

# Peak GPU memory of one section: nvidia-smi sampled every 100 ms while it runs.
MEM_PID=""
mem_start() {
  [ "$DEVICE" = cpu ] && return 0
  nvidia-smi --query-gpu=memory.used --format=csv,noheader,nounits -lms 100 >"$WORK/mem_$1.txt" 2>/dev/null &
  MEM_PID=$!
}
mem_peak() {
  [ "$DEVICE" = cpu ] && { echo "–"; return 0; }
  kill "$MEM_PID" 2>/dev/null || true; wait "$MEM_PID" 2>/dev/null || true
  sort -n "$WORK/mem_$1.txt" | tail -1 | awk '{ printf "%d MiB", $1 }'
}

# 1. Parity: inspect-pair on the fixture pair, CPU kernels against the GPU path.
log "parity (inspect-pair, n = 500)"
mem_start parity
for t in "0 50" "1 0" "3 0"; do
  set -- $t
  for side in cpu gpu; do
    if [ $side = cpu ]; then pre=(env); dev=cpu; else pre=("${gpu_env[@]}"); dev=$gpu_dev; fi
    "${pre[@]}" "$BIN/neuromorph" -q inspect-pair --weights "$PACK/weights.safetensors" \
      --x "$SHARED/fixtures/parity/faust_000_n500.off" --y "$SHARED/fixtures/parity/faust_001_n500.off" \
      --timesteps "$1" --lambda-geo "$2" --device "$dev" --json "$WORK/inspect_${1}_$side.json"
  done
  res=$(python3 - "$WORK/inspect_${1}_cpu.json" "$WORK/inspect_${1}_gpu.json" <<'EOF'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
rel = max(abs(a["loss"][k] - b["loss"][k]) / max(abs(a["loss"][k]), 1e-12) for k in ("total", "arap", "align", "geo"))
eq = min(sum(x == y for x, y in zip(a[k], b[k])) / len(a[k]) for k in ("argmax_pi", "argmax_pi_inv"))
ok = rel <= 1e-4 and eq >= 0.999
print(f"loss rel. diff {rel:.1e}, Π argmax equal {100 * eq:.2f} % {'ok' if ok else 'FAILED'}")
EOF
)
  row "parity T = $1$( [ "$2" != 0 ] && echo ", λ_geo = $2")" "$res" "≤ 1e-4, ≥ 99.9 %"
done
row "peak GPU memory, parity" "$(mem_peak parity)" ""

# 2. The training step at n = 1000 and 2000, T = 0/1/3/7; the official code on the same GPU.
have_official=false
if [ "$DEVICE" != cpu ] && [ -d "$PACK/official" ] && python3 -c 'import torch, sys; sys.exit(not torch.cuda.is_available())' 2>/dev/null; then
  have_official=true
fi
declare -A STEP
for n in 1000 2000; do
  for t in 0 1 3 7; do
    log "train step n = $n, T = $t"
    mem_start "step_${n}_$t"
    line=$("${gpu_env[@]}" "$BIN/train_step" "$SHARED" "$n" "$t" --device "$gpu_dev" --runs "$RUNS" --warmups "$WARMUPS")
    peak=$(mem_peak "step_${n}_$t")
    ours=$(echo "$line" | awk -F'|' '{ gsub(/ /, "", $7); print $7 }')
    STEP[$n.$t]=$ours
    off="–"
    if $have_official; then
      off=$(python3 scripts/time_official_gpu.py "$PACK/official" "$SHARED" "$n" "$t" --warmups "$WARMUPS" --runs "$RUNS" 2>/dev/null |
        python3 -c 'import json, sys; r = json.loads(sys.stdin.read()); print(f"{r[\"median_fwd_bwd_s\"]:.4f} s ({r[\"peak_gpu_MiB\"]:.0f} MiB)")' || echo "failed")
    fi
    row "train step n = $n, T = $t" "$ours s ($peak)" "official $off"
  done
done

# 3. This project on 2 CPU cores of the same machine, for the GPU speed-up at n = 2000.
for t in 0 7; do
  log "train step n = 2000, T = $t on 2 CPU cores"
  pin=(); command -v taskset >/dev/null && pin=(taskset -c 0,1)
  line=$(RAYON_NUM_THREADS=2 CANDLE_NUM_THREADS=1 "${pin[@]}" "$BIN/train_step" "$SHARED" 2000 "$t" --runs 3 --warmups "$(( WARMUPS > 0 ? 1 : 0 ))")
  cpu=$(echo "$line" | awk -F'|' '{ gsub(/ /, "", $7); print $7 }')
  row "train step n = 2000, T = $t, 2 CPU cores" "$cpu s" "GPU speed-up $(awk -v a="$cpu" -v b="${STEP[2000.$t]}" 'BEGIN { printf "%.1f×", a / b }')"
done

# 4. The paper preset: 2 minutes of real training (preprocessing not counted) on 16 FAUST_r shapes.
log "paper preset, preprocessing"
# The paper's preprocessing (2000-vertex sub-meshes, 64 remeshings, fast-marching geodesics), on
# the machine's CPU cores; it is not part of the training rate.
mkdir -p "$WORK/paper_meshes"
ls "$PACK/faust"/*.off | sort | head -"$SHAPES" | xargs -I{} ln -s "$PWD/{}" "$WORK/paper_meshes/"
"$BIN/neuromorph" -q preprocess "$WORK/paper_meshes" --out "$WORK/paper_data" --vertices 2000 >/dev/null
TRAIN_OUT=$WORK/paper
log "paper preset, 2 minutes of training"
mem_start paper
"${gpu_env[@]}" "$BIN/neuromorph" -q train --data "$WORK/paper_data" --preset paper --max-minutes "${CHECK_TRAIN_MINUTES:-2}" \
  --out "$TRAIN_OUT" --validate-every 0 --device "$gpu_dev" >"$WORK/paper.log" 2>&1 || train_rc=$?
# A session ended by --max-minutes exits 1 (the run is partial, to be resumed): that is expected.
if [ "${train_rc:-0}" -ne 0 ] && ! grep -q '"stopped":"time_limit"' "$WORK/paper.log"; then
  echo "device-check: training failed (exit $train_rc):" >&2; tail -5 "$WORK/paper.log" >&2
fi
peak=$(mem_peak paper)
rate=$(python3 - "$TRAIN_OUT" <<'EOF' || echo 0
import csv, os, sys
d = sys.argv[1]
rows = list(csv.DictReader(open(os.path.join(d, "train_log.csv"))))
times = list(csv.DictReader(open(os.path.join(d, ".train_log.timing.csv"))))
wall = {(t["kind"], t["step"], t["epoch"]): float(t["wall_s"]) for t in times}  # cumulative seconds
steps = [(int(r["pairs"]), wall[(r["kind"], r["step"], r["epoch"])]) for r in rows if r["kind"] == "train"]
# From the end of the first Adam step (set-up and first kernel loads excluded) to the last.
if len(steps) < 2:
    sys.exit(f"only {len(steps)} Adam steps in the time given")
(p0, w0), (p1, w1) = steps[0], steps[-1]
print(f"{(p1 - p0) / (w1 - w0):.3f}")
EOF
)
row "paper preset (T = 0, λ_geo = 50, n = 2000), 2 min" "$rate pairs/s ($peak)" ""
# The paper's 600 epochs of 6400 pairs: T0 for 300 epochs, T1 150, T3 75, T7 75; the later
# phases' rates scaled by the measured step times at n = 2000.
wall=$(awk -v r="$rate" -v s0="${STEP[2000.0]}" -v s1="${STEP[2000.1]}" -v s3="${STEP[2000.3]}" -v s7="${STEP[2000.7]}" \
  'BEGIN { if (r <= 0) { print "–"; exit } h = 6400 * (300 / r + 150 / r * s1 / s0 + 75 / r * s3 / s0 + 75 / r * s7 / s0) / 3600; printf "%.1f h (%.1f days)", h, h / 24 }')
row "paper preset, 600 epochs (extrapolated)" "$wall" "from the rate above and the step times"

{
  echo
  echo "| check | result | reference |"
  echo "|---|---|---|"
  printf '%s\n' "${ROWS[@]}"
} | tee "$OUTDIR/device_check.md"
