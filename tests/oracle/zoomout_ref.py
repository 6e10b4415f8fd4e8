"""Reference ZoomOut (Melzi et al. 2019) for tests/geometry/zoomout_oracle.rs, plain numpy/scipy.

Shape 1 = target X, shape 2 = source Y; the map p2p_21[y] = x (line y of the map file is the
0-based target vertex of source vertex y). Eigenpairs come from scipy (eigsh, shift-invert at
sigma=-1e-8) on the cotangent Laplacian and lumped mass built here (spectral_oracle.py). For each
k in k_init, k_init+step, ..., k_final:
    C = Phi2[:, :k].T @ diag(M2) @ Phi1[p2p_21, :k]
    p2p_21[y] = argmin_x || Phi2[y, :k] - (Phi1[:, :k] @ C.T)[x] ||   (ties: smallest x)

usage: zoomout_ref.py TARGET.off SOURCE.off INIT_MAP K_INIT K_FINAL STEP OUT_MAP
"""
import sys

import numpy as np

from spectral_oracle import cotan_laplacian, eigen, read_off


def nearest(points, queries, block=512):
    sq = np.einsum("ij,ij->i", points, points)
    out = np.empty(queries.shape[0], dtype=np.int64)
    for s in range(0, queries.shape[0], block):
        d = sq[None, :] - 2.0 * queries[s:s + block] @ points.T
        out[s:s + block] = np.argmin(d, axis=1)  # first minimum: the smallest index
    return out


def main():
    tgt, src, init, k0, k1, step, out = sys.argv[1:8]
    k0, k1, step = int(k0), int(k1), int(step)
    V1, F1 = read_off(tgt)
    V2, F2 = read_off(src)
    L1, m1 = cotan_laplacian(V1, F1)
    L2, m2 = cotan_laplacian(V2, F2)
    _, phi1 = eigen(L1, m1, k1)
    _, phi2 = eigen(L2, m2, k1)
    p2p = np.loadtxt(init, dtype=np.int64).reshape(-1)
    assert p2p.shape[0] == V2.shape[0], "map length differs from the source's vertex count"
    for k in range(k0, k1 + 1, step):
        C = phi2[:, :k].T @ (m2[:, None] * phi1[p2p, :k])
        p2p = nearest(phi1[:, :k] @ C.T, phi2[:, :k])
    np.savetxt(out, p2p, fmt="%d")


if __name__ == "__main__":
    main()
