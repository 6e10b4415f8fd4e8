"""Oracle for tests/geometry/decimate_oracle.rs: pymeshlab quadric edge collapse and Hausdorff-style distances.

Usage:
  decimate_oracle.py decimate OUT_DIR TARGET_VERTICES MESH.off [MESH.off ...]
      For each mesh, runs meshing_decimation_quadric_edge_collapse(targetfacenum=2(V - chi),
      optimalplacement=False, preservetopology=True), where V = TARGET_VERTICES and chi is the
      input's Euler characteristic (so that a closed mesh ends near V vertices), drops unreferenced
      vertices, writes OUT_DIR/pymeshlab_<k>.off and prints one JSON object per line:
      {"input", "output", "vertices", "faces", "targetfacenum", "seconds"}.
  decimate_oracle.py distance FULL.off MESH.off [MESH.off ...]
      For each MESH, get_hausdorff_distance in both directions (vertex sampling, samplenum = the
      sampled mesh's vertex count) and, for information, with face sampling (10 samples per vertex).
      Prints one JSON object per line: {"mesh", "vertices", "fwd_mean", "bwd_mean", "sym_mean",
      "face_fwd_mean", "face_bwd_mean", "face_sym_mean"} where fwd = full -> MESH.
"""
import json
import os
import sys
import time

import pymeshlab


def euler_characteristic(m):
    faces = m.face_matrix()
    edges = set()
    for a, b, c in faces:
        for p, q in ((a, b), (b, c), (c, a)):
            edges.add((min(p, q), max(p, q)))
    used = len(set(faces.reshape(-1).tolist()))
    return used - len(edges) + len(faces)


def decimate(out_dir, target_vertices, paths):
    for k, path in enumerate(paths):
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(path)
        chi = euler_characteristic(ms.current_mesh())
        target_faces = 2 * (target_vertices - chi)
        t0 = time.perf_counter()
        ms.meshing_decimation_quadric_edge_collapse(
            targetfacenum=target_faces, optimalplacement=False, preservetopology=True
        )
        seconds = time.perf_counter() - t0
        ms.meshing_remove_unreferenced_vertices()
        out = os.path.join(out_dir, f"pymeshlab_{k}.off")
        ms.save_current_mesh(out)
        m = ms.current_mesh()
        print(json.dumps({
            "input": path, "output": out, "vertices": m.vertex_number(), "faces": m.face_number(),
            "targetfacenum": target_faces, "seconds": seconds,
        }), flush=True)


def one_way(ms, sampled, target, face):
    n = ms.mesh(sampled).vertex_number()
    if face:
        r = ms.get_hausdorff_distance(sampledmesh=sampled, targetmesh=target, samplevert=False,
                                      sampleface=True, samplenum=10 * n)
    else:
        r = ms.get_hausdorff_distance(sampledmesh=sampled, targetmesh=target, samplevert=True, samplenum=n)
    return float(r["mean"])


def distance(full, meshes):
    for path in meshes:
        ms = pymeshlab.MeshSet()
        ms.load_new_mesh(full)
        ms.load_new_mesh(path)
        fwd, bwd = one_way(ms, 0, 1, False), one_way(ms, 1, 0, False)
        ffwd, fbwd = one_way(ms, 0, 1, True), one_way(ms, 1, 0, True)
        print(json.dumps({
            "mesh": path, "vertices": ms.mesh(1).vertex_number(),
            "fwd_mean": fwd, "bwd_mean": bwd, "sym_mean": 0.5 * (fwd + bwd),
            "face_fwd_mean": ffwd, "face_bwd_mean": fbwd, "face_sym_mean": 0.5 * (ffwd + fbwd),
        }), flush=True)


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "decimate":
        decimate(sys.argv[2], int(sys.argv[3]), sys.argv[4:])
    elif mode == "distance":
        distance(sys.argv[2], sys.argv[3:])
    else:
        sys.exit(f"unknown mode {mode!r}")
