#!/usr/bin/env python3
"""Reference values for the interpolation metrics, for tests/eval/interp_oracle.rs.

Usage: interp_oracle.py INPUT.json  ->  JSON on stdout.
Input:  {"chamfer": [{"a": [[x,y,z],...], "b": [...]}, ...],
         "jacobian": [{"V": [[...]], "F": [[i,j,k]], "U": [[...]]}, ...]}
Output: {"chamfer": [{"a_to_b": mean, "b_to_a": mean, "symmetric": mean of both}, ...],
         "jacobian": [{"singular_values": [[s1, s2, s3], ...]}, ...]}
Chamfer: open3d PointCloud.compute_point_cloud_distance (unsquared nearest-point distances), float64.
Jacobian: libigl grad(V, F) (3F x V, rows blocked by gradient component) applied to the deformed
coordinates U gives, per face f, the 3x3 ambient Jacobian J[c, d] = d u_c / d x_d = (G U)[d*F + f, c];
its singular values, descending (s3 ~ 0: the normal direction is not in the face).
"""
import json
import os
import sys


def main():
    with open(sys.argv[1]) as f:
        job = json.load(f)
    real_stdout = os.dup(1)
    os.dup2(2, 1)  # keep library chatter off the JSON

    import igl
    import numpy as np
    import open3d as o3d

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

    def cloud(p):
        pc = o3d.geometry.PointCloud()
        pc.points = o3d.utility.Vector3dVector(np.asarray(p, dtype=np.float64))
        return pc

    chamfer = []
    for pair in job.get("chamfer", []):
        a, b = cloud(pair["a"]), cloud(pair["b"])
        ab = float(np.mean(np.asarray(a.compute_point_cloud_distance(b))))
        ba = float(np.mean(np.asarray(b.compute_point_cloud_distance(a))))
        chamfer.append({"a_to_b": ab, "b_to_a": ba, "symmetric": 0.5 * (ab + ba)})

    jac = []
    for m in job.get("jacobian", []):
        V = np.asarray(m["V"], dtype=np.float64)
        F = np.asarray(m["F"], dtype=np.int64)
        U = np.asarray(m["U"], dtype=np.float64)
        G = igl.grad(V, F)
        GU = np.asarray(G @ U)  # (3F, 3)
        nf = len(F)
        J = np.stack([GU[d * nf:(d + 1) * nf, :] for d in range(3)], axis=2)  # J[f, c, d]
        s = np.linalg.svd(J, compute_uv=False)
        jac.append({"singular_values": s.tolist()})

    with os.fdopen(real_stdout, "w") as f:
        json.dump({"chamfer": chamfer, "jacobian": jac}, f)


if __name__ == "__main__":
    main()
