"""Reference Laplace-Beltrami spectrum for tests/geometry/spectral_oracle.rs.

Builds the cotangent stiffness L (positive semi-definite: L_ij = -(cot a + cot b)/2, L_ii =
-sum_j L_ij) and the barycentric lumped mass M (area/3 per incident face) from an OFF file with
numpy/scipy, independently of the Rust code, compares them with the Rust matrices dumped as text
(`i j value` lines for L, one value a line for M), and computes the first K eigenvalues of
L phi = lambda M phi with scipy.sparse.linalg.eigsh(L, k=K, M=M, sigma=-1e-8, which='LM').

usage: spectral_oracle.py MESH.off RUST_L.txt RUST_M.txt K OUT.json
writes {"n", "l_max_abs_diff", "l_max_abs", "m_max_rel_diff", "area", "eigenvalues", "cpu_s"}
"""
import json
import sys
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh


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
    return V, np.array(F, dtype=np.int64)


def cotan_laplacian(V, F):
    """Stiffness (csc, PSD) and lumped mass (vector) of a triangle mesh."""
    n = V.shape[0]
    rows, cols, vals = [], [], []
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    for k in range(3):
        # angle at corner k, between the edges to the two other corners
        i, j, o = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        u, w = V[j] - V[i], V[o] - V[i]
        cot = np.einsum("ij,ij->i", u, w) / np.linalg.norm(np.cross(u, w), axis=1)
        rows += [j, o]
        cols += [o, j]
        vals += [-0.5 * cot, -0.5 * cot]
    W = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    L = (sp.diags(-np.asarray(W.sum(axis=1)).ravel()) + W).tocsc()
    mass = np.zeros(n)
    np.add.at(mass, F.ravel(), np.repeat(double_area / 6.0, 3))
    return L, mass


def eigen(L, mass, k):
    vals, vecs = eigsh(L, k=k, M=sp.diags(mass).tocsc(), sigma=-1e-8, which="LM")
    order = np.argsort(vals)
    return vals[order], vecs[:, order]


def main():
    mesh, l_path, m_path, k, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
    V, F = read_off(mesh)
    n = V.shape[0]
    L, mass = cotan_laplacian(V, F)
    t = np.loadtxt(l_path).reshape(-1, 3)
    Lr = sp.coo_matrix((t[:, 2], (t[:, 0].astype(np.int64), t[:, 1].astype(np.int64))), shape=(n, n)).tocsc()
    mr = np.loadtxt(m_path).reshape(-1)
    diff = abs(L - Lr).max()
    t0 = time.process_time()
    vals, _ = eigen(L, mass, k)
    res = {
        "n": int(n),
        "l_max_abs_diff": float(diff),
        "l_max_abs": float(abs(L).max()),
        "m_max_rel_diff": float(np.max(np.abs(mass - mr)) / np.max(mass)),
        "area": float(mass.sum()),
        "eigenvalues": [float(v) for v in vals],
        "cpu_s": time.process_time() - t0,
    }
    with open(out, "w") as f:
        json.dump(res, f)


if __name__ == "__main__":
    main()
