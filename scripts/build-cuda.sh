#!/usr/bin/env bash
# Builds neuromorph with the `cuda` feature on a machine without a GPU or a CUDA install: the CUDA
# toolkit comes from NVIDIA's wheels on PyPI, into a venv of its own.
#
#   scripts/build-cuda.sh            # → target/cuda/release/neuromorph (+ examples/train_step)
#
# Environment (all optional):
#   CUDA_COMPUTE_CAP   GPU architecture the kernels are built for (default 90: H100/H200)
#   CUDA_VENV          where the toolkit wheels go (default .venv-cuda, git-ignored)
#   CARGO_TARGET_DIR   default target/cuda, so that the CPU build in target/release is untouched
#
# Why each step:
# - CUDA 13.0 toolkit: the cu12 `nvidia-cuda-nvcc-cu12` wheels hold ptxas but no nvcc driver, the
#   cu13 ones hold nvcc. 13.0 is the oldest cu13 release, so the PTX it writes (ISA 9.0) loads on
#   every driver from the 580 series on; cudarc 0.19 (candle's CUDA layer) knows 13.0–13.4.
# - candle's kernels are compiled to PTX (and one static library) by nvcc at build time, with the
#   compute capability set explicitly because there is no GPU here for nvidia-smi to ask.
# - cudarc links the CUDA libraries dynamically: cuBLAS, cuRAND, NVRTC and the runtime come from
#   the wheels (linked by their sonames); the driver library libcuda.so.1 is part of the GPU driver,
#   never of a toolkit, so the link uses a stub of it (as the CUDA toolkit's lib64/stubs does) that
#   is generated from the driver symbols cudarc declares. At run time the real driver and the CUDA
#   libraries of the GPU machine are used (scripts/device-check.sh sets LD_LIBRARY_PATH).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

CAP=${CUDA_COMPUTE_CAP:-90}
VENV=${CUDA_VENV:-.venv-cuda}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target/cuda}
# Pinned: one toolkit release (13.0 update 2's components), known to build candle 0.11 here.
WHEELS=(
  nvidia-cuda-nvcc==13.0.88
  nvidia-cuda-crt==13.0.88
  nvidia-nvvm==13.0.88
  nvidia-cuda-runtime==13.0.96
  nvidia-cuda-cccl==13.0.85
  nvidia-cuda-nvrtc==13.0.88
  nvidia-cublas==13.0.2.14
  nvidia-curand==10.4.0.35
)

if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --disable-pip-version-check --quiet "${WHEELS[@]}"
CUDA_ROOT=$("$VENV/bin/python" -c 'import nvidia, os; print(os.path.join(list(nvidia.__path__)[0], "cu13"))')
[ -x "$CUDA_ROOT/bin/nvcc" ] || { echo "build-cuda: no nvcc in $CUDA_ROOT" >&2; exit 1; }

# Link-time library folder: unversioned names for the linker, and the driver stub.
LINK_DIR=$CARGO_TARGET_DIR/cuda-link
mkdir -p "$LINK_DIR"
for lib in cublas.so.13 cublasLt.so.13 curand.so.10 nvrtc.so.13 cudart.so.13; do
  ln -sf "$CUDA_ROOT/lib/lib$lib" "$LINK_DIR/lib${lib%%.so.*}.so"
done
CUDARC_SRC=$(cargo metadata --format-version 1 --features cuda 2>/dev/null |
  "$VENV/bin/python" -c 'import json, sys, os
d = json.load(sys.stdin)
print(next(os.path.dirname(p["manifest_path"]) for p in d["packages"] if p["name"] == "cudarc"))')
if [ ! -f "$LINK_DIR/libcuda.so" ] || [ "$CUDARC_SRC/src/driver/sys/mod.rs" -nt "$LINK_DIR/libcuda.so" ]; then
  grep -o 'pub unsafe fn cu[A-Za-z0-9_]*' "$CUDARC_SRC/src/driver/sys/mod.rs" | sed 's/pub unsafe fn //' | sort -u |
    awk '{ print "int " $1 "(void) { return 999; } /* CUDA_ERROR_UNKNOWN: a stub, never loaded */" }' >"$LINK_DIR/libcuda_stub.c"
  cc -shared -fPIC -Wl,-soname,libcuda.so.1 -o "$LINK_DIR/libcuda.so" "$LINK_DIR/libcuda_stub.c"
fi

export CUDA_ROOT CUDA_HOME=$CUDA_ROOT CUDA_PATH=$CUDA_ROOT NVCC=$CUDA_ROOT/bin/nvcc
export PATH=$CUDA_ROOT/bin:$PATH
export CUDA_COMPUTE_CAP=$CAP CUDARC_CUDA_VERSION=13000
export LIBRARY_PATH=$PWD/$LINK_DIR${LIBRARY_PATH:+:$LIBRARY_PATH}
# RUSTFLAGS replaces .cargo/config.toml's target-cpu=native: the binary is built here to run on
# the GPU machine, whose CPU may lack this one's extensions; x86-64-v3 (AVX2, FMA) runs on every
# x86-64 server of the last decade.
export RUSTFLAGS="${RUSTFLAGS:--C target-cpu=x86-64-v3} -L native=$PWD/$LINK_DIR"

echo "build-cuda: nvcc $("$NVCC" --version | sed -n 's/.*release \([0-9.]*\).*/\1/p'), sm_$CAP, into $CARGO_TARGET_DIR"
cargo build --release --features cuda --bin neuromorph --example train_step
echo "build-cuda: $CARGO_TARGET_DIR/release/neuromorph"
