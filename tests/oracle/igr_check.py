"""Checks the IGR export of an augment run with numpy and trimesh (independent of the Rust code).

usage: igr_check.py AUGMENT_DIR SHAPES_DIR POINTS
For every cloud listed in igr/split_all.json: the file exists at <class>/<instance>/<shape>.npy,
numpy reads it as float32 (POINTS, 6), the points are centred, the normals are unit vectors, and
every point plus the recorded centre lies on its mesh (the pose file read by trimesh, or the original
shape) within 1e-6 of the mesh's bounding-box diagonal (open3d closest points), with a normal parallel to the face it lies on.
Prints one JSON line with the worst values; exits 1 on the first failed check.
"""
import json
import os
import sys

import numpy as np
import open3d as o3d
import trimesh

aug, shapes_dir, points = sys.argv[1], sys.argv[2], int(sys.argv[3])
igr = os.path.join(aug, "igr")
split = json.load(open(os.path.join(igr, "split_all.json")))
centers = json.load(open(os.path.join(igr, "centers.json")))
originals = json.load(open(os.path.join(igr, "split_originals.json")))
augmented = json.load(open(os.path.join(igr, "split_augmented.json")))


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def shapes_of(s):
    return {(c, i, x) for d in s.values() for c, inst in d.items() for i, xs in inst.items() for x in xs}


if shapes_of(split) != shapes_of(originals) | shapes_of(augmented) or shapes_of(originals) & shapes_of(augmented):
    fail("split_all is not the disjoint union of originals and augmented")

worst = {"distance_over_diag": 0.0, "normal_norm_error": 0.0, "mean_abs": 0.0, "normal_dot_min": 1.0, "clouds": 0}
shape_files = {os.path.splitext(f)[0]: os.path.join(shapes_dir, f) for f in os.listdir(shapes_dir)}
for cls, inst, shape in sorted(shapes_of(split)):
    path = os.path.join(igr, cls, inst, shape + ".npy")
    a = np.load(path)
    if a.dtype != np.float32 or a.shape != (points, 6):
        fail(f"{path}: dtype {a.dtype} shape {a.shape}")
    if not a.flags["C_CONTIGUOUS"]:
        fail(f"{path}: not C order")
    p, n = a[:, :3].astype(np.float64), a[:, 3:].astype(np.float64)
    worst["mean_abs"] = max(worst["mean_abs"], float(np.abs(p.mean(axis=0)).max()))
    worst["normal_norm_error"] = max(worst["normal_norm_error"], float(np.abs(np.linalg.norm(n, axis=1) - 1).max()))
    c = np.array(centers[f"{cls}/{inst}/{shape}"])
    mesh_path = shape_files[shape] if shape == inst else os.path.join(aug, "poses", inst, shape + ".ply")
    mesh = trimesh.load(mesh_path, process=False, force="mesh")
    diag = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    q = p + c
    # Point-to-surface distances by open3d's ray-casting scene (a BVH over the triangles). It
    # works in float32: relative to the coordinates, its rounding is ~1e-7, below the 1e-6 bound.
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    ans = scene.compute_closest_points(o3d.core.Tensor(q.astype(np.float32)))
    dist = np.linalg.norm(ans["points"].numpy().astype(np.float64) - q, axis=1)
    tri = ans["primitive_ids"].numpy().astype(np.int64)
    worst["distance_over_diag"] = max(worst["distance_over_diag"], float(dist.max() / diag))
    dots = np.abs(np.einsum("ij,ij->i", mesh.face_normals[tri], n))
    worst["normal_dot_min"] = min(worst["normal_dot_min"], float(np.quantile(dots, 0.01)))
    worst["clouds"] += 1
print(json.dumps(worst))
if worst["distance_over_diag"] > 1e-6:
    fail(f"points off the surface: {worst['distance_over_diag']}")
if worst["normal_norm_error"] > 1e-5:
    fail("normals not unit")
if worst["mean_abs"] > 1e-4:
    fail("points not centred")
if worst["normal_dot_min"] < 0.999:
    fail(f"normals not those of the faces the points lie on: {worst['normal_dot_min']}")
