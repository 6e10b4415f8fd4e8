"""Times the official NeuroMorph training step (forward + loss + backward, no optimiser step) on
a GPU, with the protocol of examples/train_step.rs: the decimated FAUST_r 000 -> 001 pair at n
vertices, fresh Shape objects every run, weights from torch.manual_seed(0), lambda_geo = 50 for
T = 0 (else 0), the Euclidean distance matrix as D, 2 warm-ups, median of the timed runs.

usage: python3 scripts/time_official_gpu.py OFFICIAL_DIR SHARED_DIR N T [--warmups 2] [--runs 5]
  OFFICIAL_DIR: an unmodified checkout of github.com/facebookresearch/neuromorph (not in this repo)
  SHARED_DIR:   the folder holding fixtures/parity/faust_00{0,1}_n{N}.off
Prints one JSON line: the median seconds and the peak GPU memory torch allocated.
"""
import argparse
import json
import os
import sys
import time

ap = argparse.ArgumentParser()
ap.add_argument("official")
ap.add_argument("shared")
ap.add_argument("n", type=int)
ap.add_argument("T", type=int)
ap.add_argument("--warmups", type=int, default=2)
ap.add_argument("--runs", type=int, default=5)
a = ap.parse_args()
sys.path.insert(0, os.path.abspath(a.official))

import warnings

warnings.filterwarnings("ignore")
import numpy as np
import torch

if not torch.cuda.is_available():
    sys.exit("time_official_gpu: torch sees no GPU")
dev = torch.device("cuda")
# The official code picks its device itself (param.device: cuda when available).
from model.interpolation_net import InterpolationModGeoEC, NetParam  # noqa: E402
from utils.arap_interpolation import ArapInterpolationEnergy  # noqa: E402
from utils.shape_utils import Shape  # noqa: E402


def read_off(p):
    tok = open(p).read().split()
    n, f = int(tok[1]), int(tok[2])
    v = np.array(tok[4 : 4 + 3 * n], np.float32).reshape(n, 3)
    t = np.array(tok[4 + 3 * n : 4 + 3 * n + 4 * f], np.int64).reshape(f, 4)[:, 1:]
    return torch.from_numpy(v).to(dev), torch.from_numpy(t).to(dev)


data = []
for sid in (0, 1):
    v, f = read_off(os.path.join(a.shared, "fixtures", "parity", f"faust_{sid:03d}_n{a.n}.off"))
    data.append((v, f, torch.cdist(v, v)))
torch.manual_seed(0)
model = InterpolationModGeoEC(ArapInterpolationEnergy(), NetParam()).to(dev)
model.param.num_timesteps = a.T
model.param.lambd_geo = 50 if a.T == 0 else 0
model.train()
times = []
torch.cuda.reset_peak_memory_stats()
for it in range(a.warmups + a.runs):
    model.zero_grad(set_to_none=True)
    torch.cuda.synchronize()
    t0 = time.perf_counter()
    shapes = []
    for v, f, d in data:
        s = Shape(v.clone(), f.clone())
        s.D = d
        shapes.append(s)
    loss, _ = model(*shapes)
    loss.backward()
    torch.cuda.synchronize()
    if it >= a.warmups:
        times.append(time.perf_counter() - t0)
print(
    json.dumps(
        {
            "n": a.n,
            "num_timesteps": a.T,
            "median_fwd_bwd_s": float(np.median(times)),
            "all_s": times,
            "peak_gpu_MiB": torch.cuda.max_memory_allocated() / 2**20,
            "torch": torch.__version__,
            "gpu": torch.cuda.get_device_name(0),
        }
    )
)
