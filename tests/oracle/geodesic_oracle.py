"""Reference geodesic distances for tests/geometry/geodesic_oracle.rs and the geodesic benchmarks.

For one OFF mesh and a list of source vertices, writes a JSON object with, per source, the
distances of every vertex from
  exact          pygeodesic PyGeodesicAlgorithmExact (MMP exact polyhedral geodesics),
  pp3d_fmm       potpourri3d MeshFastMarchingDistanceSolver (geometry-central fast marching;
                 a source vertex is the surface point (vertex, [])),
  pp3d_heat      potpourri3d MeshHeatMethodDistanceSolver (heat method, default t_coef=1),
plus timings in seconds (solver construction, mean per source): wall clock (`*_s` keys in
"timing_s") and process CPU time ("cpu_s"), the latter being robust on a loaded machine. Any vertex no face uses must be
absent (pygeodesic rejects such meshes), so the caller passes clean meshes.

usage: geodesic_oracle.py MESH.off SOURCES(comma-separated) OUT.json [--timing-only]
"""
import json
import sys
import time

import numpy as np


def read_off(path):
    tok = []
    with open(path) as f:
        for line in f:
            line = line.split("#")[0].split()
            tok.extend(line)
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
    mesh, srcs, out = sys.argv[1], sys.argv[2], sys.argv[3]
    timing_only = "--timing-only" in sys.argv[4:]
    V, F = read_off(mesh)
    sources = [int(s) for s in srcs.split(",") if s]
    res = {"n_vertices": int(V.shape[0]), "sources": sources, "timing_s": {}, "cpu_s": {}}
    clock = {}

    def tick(name):
        clock[name] = (time.perf_counter(), time.process_time())

    def record(key, a, b, per=1):
        res["timing_s"][key] = (clock[b][0] - clock[a][0]) / per
        res["cpu_s"][key] = (clock[b][1] - clock[a][1]) / per

    import potpourri3d as pp3d

    ns = max(len(sources), 1)
    tick(0)
    fmm = pp3d.MeshFastMarchingDistanceSolver(V, F)
    tick(1)
    res["pp3d_fmm"] = [list(map(float, fmm.compute_distance([[(s, [])]]))) for s in sources]
    tick(2)
    record("pp3d_fmm_setup", 0, 1)
    record("pp3d_fmm_per_source", 1, 2, ns)

    tick(0)
    heat = pp3d.MeshHeatMethodDistanceSolver(V, F)
    tick(1)
    res["pp3d_heat"] = [list(map(float, heat.compute_distance(s))) for s in sources]
    tick(2)
    record("pp3d_heat_setup", 0, 1)
    record("pp3d_heat_per_source", 1, 2, ns)
    # The one-off call (set-up + one solve), what a user of potpourri3d.compute_distance pays.
    tick(0)
    pp3d.compute_distance(V, F, sources[0])
    tick(1)
    record("pp3d_heat_oneoff", 0, 1)

    if not timing_only:
        import pygeodesic.geodesic as geodesic

        tick(0)
        exact = geodesic.PyGeodesicAlgorithmExact(V, F)
        res["exact"] = []
        for s in sources:
            d, _ = exact.geodesicDistances(np.array([s]), None)
            res["exact"].append(list(map(float, d)))
        tick(1)
        record("exact_per_source", 0, 1, ns)

    for k in ("pp3d_fmm", "pp3d_heat", "exact"):
        if k in res:  # JSON has no infinity: unreachable vertices become null
            res[k] = [[x if np.isfinite(x) else None for x in row] for row in res[k]]
    with open(out, "w") as f:
        json.dump(res, f)


if __name__ == "__main__":
    main()
