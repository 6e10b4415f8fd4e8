#!/usr/bin/env python3
"""Reference mesh measures from pymeshlab and open3d, for tests/geometry/mesh_oracle.rs.

Usage: mesh_oracle.py MESH...   (or a JSON list of paths on stdin when no argument is given)

Writes one JSON object to stdout: {"meshes": [ {...}, ... ]} in input order. Per mesh:
  path, vertices (pymeshlab's loaded positions, float64, for order checks), faces (pymeshlab's),
  o3d_n_vertices / o3d_n_faces / o3d_max_abs_vs_pymeshlab (open3d's loaded positions vs pymeshlab's;
  open3d parses OFF coordinates in float32, so this is ~1e-8 there), o3d_faces (only where they differ),
  o3d_faces_equal_pymeshlab, face_areas (numpy, float64, from pymeshlab's arrays),
  surface_area (pymeshlab get_geometric_measures: float32 precision), surface_area_f64 (exact sum
  of face_areas), normals_area (open3d compute_vertex_normals on pymeshlab's positions),
  normals_angle (pymeshlab compute_normal_per_vertex 'By Angle'), topology (pymeshlab
  get_topological_measures, verbatim), vertex_graph_components (scipy, over referenced vertices:
  faces sharing only a vertex count as connected, unlike pymeshlab's edge-connected count).
Library chatter on fd 1 is diverted to stderr so stdout carries only the JSON.
"""
import json
import math
import os
import sys


def measure(path):
    """All reference values of one mesh (runs in a fresh child process, see main)."""
    import numpy as np
    import open3d as o3d
    import pymeshlab
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    m = ms.current_mesh()
    V = np.asarray(m.vertex_matrix(), dtype=np.float64)
    F = np.asarray(m.face_matrix(), dtype=np.int64).reshape(-1, 3)
    topo = ms.get_topological_measures()
    geo = ms.get_geometric_measures()
    ms.compute_normal_per_vertex(weightmode="By Angle")
    n_angle = np.asarray(ms.current_mesh().vertex_normal_matrix(), dtype=np.float64)

    tm = o3d.io.read_triangle_mesh(path)
    Vo = np.asarray(tm.vertices, dtype=np.float64)
    Fo = np.asarray(tm.triangles, dtype=np.int64).reshape(-1, 3)
    # open3d's OFF reader rounds through float32: take pymeshlab's float64 positions (checked
    # against ours by the test) and open3d's own face list (it keeps index-degenerate faces).
    if len(Vo) == len(V):
        tm = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(Fo))
    tm.compute_vertex_normals()
    n_area = np.asarray(tm.vertex_normals, dtype=np.float64)

    cross = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    areas = 0.5 * np.linalg.norm(cross, axis=1)

    n = len(V)
    referenced = np.zeros(n, dtype=bool)
    referenced[F.ravel()] = True
    rows = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    cols = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    g = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    vgc = int(len(np.unique(labels[referenced]))) if referenced.any() else 0

    same_shape = Vo.shape == V.shape
    return {
        "path": path,
        "vertices": V.tolist(),
        "faces": F.tolist(),
        "o3d_n_vertices": int(len(Vo)),
        "o3d_n_faces": int(len(Fo)),
        "o3d_max_abs_vs_pymeshlab": (float(np.abs(Vo - V).max()) if n else 0.0) if same_shape else None,
        "o3d_faces": Fo.tolist() if Fo.shape != F.shape or not np.array_equal(Fo, F) else None,
        "face_areas": areas.tolist(),
        "surface_area": float(geo["surface_area"]) if "surface_area" in geo else None,
        "surface_area_f64": math.fsum(areas.tolist()),
        "normals_area": n_area.tolist() if len(n_area) == len(Vo) else None,
        "normals_angle": n_angle.tolist(),
        "topology": {k: (v if isinstance(v, (bool, int, float)) else str(v)) for k, v in topo.items()},
        "vertex_graph_components": vgc,
    }


def main():
    paths = sys.argv[1:] or json.load(sys.stdin)
    # C++ libraries print to fd 1; keep the real stdout for the JSON only.
    real_stdout = os.dup(1)
    os.dup2(2, 1)
    # pymeshlab 2025.7 carries state from one mesh to the next: after some sequences of meshes,
    # get_topological_measures reports 3 non-manifold edges on a mesh that has 1 (and 1 when run
    # alone). Each mesh is therefore measured in its own child, forked from this clean parent.
    # Import and initialise the libraries once here so every child starts warm (the first call
    # loads pymeshlab's plugins: ~0.6 s). The warm-up mesh is a closed tetrahedron, the same for
    # every child, so each child's state is the same regardless of the mesh list.
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        warm = os.path.join(d, "warm.off")
        with open(warm, "w") as f:
            f.write("OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n")
        measure(warm)

    out = []
    for path in paths:
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            status = 0
            try:
                with os.fdopen(w, "w") as f:
                    json.dump(measure(path), f)
            except BaseException:
                import traceback

                traceback.print_exc()
                status = 1
            os._exit(status)
        os.close(w)
        with os.fdopen(r) as f:
            text = f.read()
        _, status = os.waitpid(pid, 0)
        if status != 0:
            sys.exit(f"mesh_oracle: measuring {path} failed")
        out.append(json.loads(text))
    with os.fdopen(real_stdout, "w") as f:
        json.dump({"meshes": out}, f)


if __name__ == "__main__":
    main()
