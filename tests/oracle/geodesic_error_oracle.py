"""Reference geodesic errors for tests/eval/geodesic_oracle.rs.

For one target mesh (OFF) and a list of (true vertex, predicted vertex) pairs, computes the
normalised geodesic error of every pair with exact polyhedral geodesics (pygeodesic
PyGeodesicAlgorithmExact, MMP), one exact field per distinct true vertex:

    err = D_exact(true, predicted) / sqrt(total area)

and writes {"n_vertices", "area", "errors": [...], "cpu_s"} as JSON. The total area is computed
here with numpy (independently of the Rust code). The mesh must have no unreferenced vertex
(pygeodesic rejects them).

usage: geodesic_error_oracle.py TARGET.off PAIRS.json OUT.json
PAIRS.json: {"pairs": [[true, predicted], ...]} (0-based vertex indices)
"""
import json
import sys
import time

import numpy as np


def read_off(path):
    tok = []
    with open(path) as f:
        for line in f:
            tok.extend(line.split("#")[0].split())
    assert tok[0] == "OFF", f"{path}: not an OFF file"
    nv, nf = int(tok[1]), int(tok[2])
    p = 4
    V = np.array(tok[p:p + 3 * nv], dtype=np.float64).reshape(nv, 3)
    p += 3 * nv
    F = []
    for _ in range(nf):
        k = int(tok[p])
        idx = [int(x) for x in tok[p + 1:p + 1 + k]]
        p += 1 + k
        for j in range(1, k - 1):
            F.append([idx[0], idx[j], idx[j + 1]])
    return V, np.array(F, dtype=np.int32)


def main():
    mesh, pairs_path, out = sys.argv[1], sys.argv[2], sys.argv[3]
    V, F = read_off(mesh)
    with open(pairs_path) as f:
        pairs = json.load(f)["pairs"]
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    import pygeodesic.geodesic as geodesic

    t0 = time.process_time()
    algo = geodesic.PyGeodesicAlgorithmExact(V, F)
    fields = {}
    errors = []
    for t, p in pairs:
        if t not in fields:
            d, _ = algo.geodesicDistances(np.array([t]), None)
            fields[t] = d
        errors.append(float(fields[t][p]) / float(np.sqrt(area)))
    res = {"n_vertices": int(V.shape[0]), "area": float(area), "errors": errors,
           "cpu_s": time.process_time() - t0}
    with open(out, "w") as f:
        json.dump(res, f)


if __name__ == "__main__":
    main()
