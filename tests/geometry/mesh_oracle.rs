//! Mesh measures and topology against pymeshlab and open3d (`tests/oracle/mesh_oracle.py`) on real
//! shapes (FAUST_r, SMAL_r, FAUST registrations), generated figures and hand-made meshes with
//! boundaries, non-manifold edges, bow-tie vertices, unreferenced vertices and degenerate faces.
//!
//! Loading goes through our reader and through the libraries' readers, so vertex order and face
//! lists are checked first; the measures are then compared element by element.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use neuromorph::geometry::{face_areas, total_area, vertex_normals, NormalWeighting};
use neuromorph::math::Vec3;
use neuromorph::mesh::io::read_mesh;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::shapes::{generate, FigureKind, GenerateConfig};

#[derive(serde::Deserialize)]
struct OracleOut {
    meshes: Vec<OracleMesh>,
}

#[derive(serde::Deserialize)]
struct OracleMesh {
    path: String,
    vertices: Vec<[f64; 3]>,
    faces: Vec<[u32; 3]>,
    o3d_n_vertices: usize,
    o3d_max_abs_vs_pymeshlab: Option<f64>,
    /// open3d's faces, present only where they differ from pymeshlab's.
    o3d_faces: Option<Vec<[u32; 3]>>,
    face_areas: Vec<f64>,
    surface_area: Option<f64>,
    surface_area_f64: f64,
    normals_area: Option<Vec<[f64; 3]>>,
    normals_angle: Vec<[f64; 3]>,
    topology: PymeshlabTopology,
    vertex_graph_components: usize,
}

/// The keys of pymeshlab `get_topological_measures()` that we compare.
#[derive(serde::Deserialize)]
struct PymeshlabTopology {
    boundary_edges: usize,
    connected_components_number: usize,
    non_two_manifold_edges: usize,
    non_two_manifold_vertices: usize,
    unreferenced_vertices: usize,
    vertices_number: usize,
    faces_number: usize,
}

/// A mesh to compare and the group it is counted in.
struct Case {
    group: &'static str,
    path: PathBuf,
}

fn sorted_glob(dir: &Path, ext: &str, prefix: &str, take: usize) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|it| it.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    v.retain(|p| {
        p.extension().is_some_and(|e| e == ext)
            && p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix))
    });
    v.sort();
    v.into_iter().take(take).collect()
}

/// Writes an OFF file with round-trip exact coordinates (Rust's shortest representation).
fn write_off(path: &Path, mesh: &Mesh) {
    let mut s = format!("OFF\n{} {} 0\n", mesh.n_vertices(), mesh.n_faces());
    for v in mesh.vertices() {
        s += &format!("{:?} {:?} {:?}\n", v.x, v.y, v.z);
    }
    for f in mesh.faces() {
        s += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    std::fs::write(path, s).expect("write temp OFF");
}

/// Hand-made meshes with the features real data rarely has. Coordinates are irrational-ish so no
/// normal is accidentally axis-aligned.
fn synthetic_meshes() -> Vec<(&'static str, Mesh)> {
    let p = |x: f64, y: f64, z: f64| Vec3::new(x + 0.1 * (3.0 * y).sin(), y + 0.07 * (5.0 * x).cos(), z + 0.05 * x * y);
    // 5×4 grid patch (boundary), plus two unreferenced vertices, one in the middle of the list.
    let mut v = Vec::new();
    let mut f = Vec::new();
    for j in 0..4 {
        for i in 0..5 {
            v.push(p(i as f64 * 0.31, j as f64 * 0.27, 0.02 * (i * j) as f64));
        }
    }
    for j in 0..3u32 {
        for i in 0..4u32 {
            let a = j * 5 + i;
            f.push([a, a + 1, a + 6]);
            f.push([a, a + 6, a + 5]);
        }
    }
    v.insert(7, Vec3::new(4.0, 4.0, 4.0));
    let f: Vec<[u32; 3]> = f.into_iter().map(|t| t.map(|k| if k >= 7 { k + 1 } else { k })).collect();
    v.push(Vec3::new(-3.0, 2.5, 1.25));
    let patch = Mesh::new(v, f).unwrap();

    // A fin: three triangles on edge (0,1) (non-manifold edge), and a second fan touching vertex 2
    // only (a bow-tie vertex: one component by vertices, two by edges).
    let fin = Mesh::new(
        vec![
            p(0.0, 0.0, 0.0),
            p(1.0, 0.0, 0.1),
            p(0.2, 1.0, 0.0),
            p(0.1, -1.0, 0.3),
            p(0.3, 0.1, 1.0),
            p(0.9, 1.9, 0.4),
            p(-0.5, 1.8, 0.2),
        ],
        vec![[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 5, 6]],
    )
    .unwrap();

    // Two closed tetrahedra (two components) after a stray first vertex.
    let tet =
        |o: Vec3, s: f64| [o, o + Vec3::new(s, 0.1, 0.0), o + Vec3::new(0.2, s, 0.05), o + Vec3::new(0.1, 0.15, s)];
    let mut v = vec![Vec3::new(10.0, 10.0, 10.0)];
    v.extend(tet(Vec3::new(0.0, 0.0, 0.0), 1.0));
    v.extend(tet(Vec3::new(3.0, 0.5, -1.0), 0.7));
    let mut f = Vec::new();
    for b in [1u32, 5] {
        f.extend([[b, b + 2, b + 1], [b, b + 1, b + 3], [b, b + 3, b + 2], [b + 1, b + 2, b + 3]]);
    }
    let two_tets = Mesh::new(v, f).unwrap();

    // A strip with an index-degenerate face (pymeshlab drops it on load).
    let degenerate = Mesh::new(
        vec![p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.2), p(1.1, 1.0, 0.1), p(0.5, 2.0, 0.3)],
        vec![[0, 1, 2], [1, 3, 2], [2, 2, 3], [2, 3, 4]],
    )
    .unwrap();
    vec![
        ("patch_unreferenced", patch),
        ("fin_bowtie", fin),
        ("two_tetrahedra", two_tets),
        ("index_degenerate", degenerate),
    ]
}

/// Per vertex, ‖Σ w_f n_f‖ / Σ w_f for unit face normals n_f: near 0 where the faces around a vertex
/// cancel (e.g. a doubled, oppositely oriented sheet), so the normal direction is rounding noise.
fn normal_conditioning(mesh: &Mesh, weighting: NormalWeighting) -> Vec<f64> {
    let mut sum = vec![Vec3::zeros(); mesh.n_vertices()];
    let mut weight = vec![0.0; mesh.n_vertices()];
    for (f, tri) in mesh.faces().iter().enumerate() {
        let p = mesh.triangle(f);
        let c = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let len = c.norm();
        if len == 0.0 {
            continue;
        }
        for k in 0..3 {
            let w = match weighting {
                NormalWeighting::Area => len,
                NormalWeighting::Angle => (p[(k + 1) % 3] - p[k]).angle(&(p[(k + 2) % 3] - p[k])),
                NormalWeighting::Uniform => 1.0,
            };
            sum[tri[k] as usize] += c / len * w;
            weight[tri[k] as usize] += w;
        }
    }
    sum.iter().zip(&weight).map(|(s, &w)| if w > 0.0 { s.norm() / w } else { 0.0 }).collect()
}

fn angle_between(a: &Vec3, b: &Vec3) -> f64 {
    a.cross(b).norm().atan2(a.dot(b))
}

/// Largest errors over all meshes, for the summary line.
#[derive(Default)]
struct Worst {
    area_rel: f64,
    total_rel: f64,
    normal_area_rad: f64,
    normal_angle_rad: f64,
    skipped_normals: usize,
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn mesh_measures_match_pymeshlab_and_open3d() {
    let Some(python) = common::oracle_python() else {
        return common::skip("oracle python (NEUROMORPH_ORACLE_PYTHON or .venv-oracle) not found");
    };
    let Some(shared) = common::shared_dir() else {
        return common::skip("../shared (real meshes) not found");
    };
    let data = shared.join("data");
    let tmp = tempfile::tempdir().unwrap();
    // NEUROMORPH_ORACLE_KEEP=1 keeps the written meshes for debugging a mismatch.
    let tmp_path = if std::env::var_os("NEUROMORPH_ORACLE_KEEP").is_some() {
        let p = tmp.keep();
        eprintln!("note: meshes kept in {}", p.display());
        p
    } else {
        tmp.path().to_path_buf()
    };

    let mut cases: Vec<Case> = Vec::new();
    for p in sorted_glob(&data.join("faust_r/shapes"), "off", "", 6) {
        cases.push(Case { group: "faust_r", path: p });
    }
    for sub in ["shapes_train", "shapes_test"] {
        for p in sorted_glob(&data.join("smal_r").join(sub), "off", "", 3) {
            cases.push(Case { group: "smal_r", path: p });
        }
    }
    for p in sorted_glob(&data.join("faust_reg"), "ply", "tr_reg_00", 2) {
        cases.push(Case { group: "faust_reg", path: p });
    }
    for kind in [FigureKind::Humanoid, FigureKind::Quadruped] {
        for g in generate(&GenerateConfig { kind, count: 2, seed: 7 }).unwrap() {
            let path = tmp_path.join(format!("{}.off", g.name));
            write_off(&path, &g.mesh);
            cases.push(Case { group: "generated", path });
        }
    }
    for (name, mesh) in synthetic_meshes() {
        let path = tmp_path.join(format!("{name}.off"));
        write_off(&path, &mesh);
        cases.push(Case { group: "synthetic", path });
    }
    let count = |g: &str| cases.iter().filter(|c| c.group == g).count();
    assert!(
        count("faust_r") >= 5 && count("smal_r") >= 5 && count("faust_reg") >= 2,
        "too few real meshes found under {}",
        data.display()
    );

    let script = common::repo_root().join("tests/oracle/mesh_oracle.py");
    let out =
        Command::new(&python).arg(&script).args(cases.iter().map(|c| &c.path)).output().expect("run mesh_oracle.py");
    assert!(out.status.success(), "mesh_oracle.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let oracle: OracleOut = serde_json::from_slice(&out.stdout).expect("parse oracle JSON");
    assert_eq!(oracle.meshes.len(), cases.len());

    let mut worst = Worst::default();
    for (case, o) in cases.iter().zip(&oracle.meshes) {
        let name = case.path.display().to_string();
        assert_eq!(o.path, name);
        let mesh = read_mesh(&case.path).unwrap_or_else(|e| panic!("our reader: {e}"));
        check_mesh(&name, &mesh, o, &mut worst);
    }

    let n_vertices: usize = oracle.meshes.iter().map(|m| m.vertices.len()).sum();
    assert!(worst.skipped_normals * 100 <= n_vertices, "{} of {n_vertices} normals skipped", worst.skipped_normals);
    println!(
        "oracle: compared {} meshes (faust_r {}, smal_r {}, faust_reg {}, generated {}, synthetic {})",
        cases.len(),
        count("faust_r"),
        count("smal_r"),
        count("faust_reg"),
        count("generated"),
        count("synthetic")
    );
    println!(
        "oracle: worst face-area rel err {:.2e}, total-area rel err {:.2e}, area-normal angle {:.2e} rad (open3d), \
         angle-normal angle {:.2e} rad (pymeshlab), {} vertices without a normal skipped",
        worst.area_rel, worst.total_rel, worst.normal_area_rad, worst.normal_angle_rad, worst.skipped_normals
    );
}

fn check_mesh(name: &str, mesh: &Mesh, o: &OracleMesh, worst: &mut Worst) {
    // Same vertices in the same order as both libraries loaded them.
    assert_eq!(mesh.n_vertices(), o.vertices.len(), "{name}: vertex count vs pymeshlab");
    assert_eq!(mesh.n_vertices(), o.o3d_n_vertices, "{name}: vertex count vs open3d");
    // open3d parses OFF in float32 (its normals are computed on pymeshlab's float64 positions).
    let o3d_err = o.o3d_max_abs_vs_pymeshlab.expect("open3d loaded a different vertex count");
    assert!(
        o3d_err <= 1e-6 * o.vertices.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs())),
        "{name}: open3d positions off by {o3d_err:e}"
    );
    let scale = neuromorph::geometry::bounding_box(mesh).map_or(1.0, |b| b.diagonal()).max(1e-300);
    let pos_err = mesh
        .vertices()
        .iter()
        .zip(&o.vertices)
        .map(|(a, b)| (a - Vec3::new(b[0], b[1], b[2])).amax())
        .fold(0.0, f64::max);
    assert!(pos_err <= 1e-14 * scale, "{name}: positions differ from pymeshlab's by {pos_err:e} (order or parsing)");

    // pymeshlab drops index-degenerate faces on load; open3d keeps every face.
    let topo_full = Topology::of(mesh);
    let kept: Vec<[u32; 3]> = mesh
        .faces()
        .iter()
        .enumerate()
        .filter(|(f, _)| topo_full.index_degenerate_faces.binary_search(f).is_err())
        .map(|(_, t)| *t)
        .collect();
    assert_eq!(kept, o.faces, "{name}: faces (without index-degenerate ones) differ from pymeshlab's");
    if let Some(f3) = &o.o3d_faces {
        assert_eq!(mesh.faces(), &f3[..], "{name}: faces differ from open3d's");
    }
    let clean = Mesh::new(mesh.vertices().to_vec(), kept).unwrap();

    // Areas.
    let ours = face_areas(&clean);
    let total = total_area(mesh);
    for (f, (a, b)) in ours.iter().zip(&o.face_areas).enumerate() {
        let err = (a - b).abs();
        assert!(err <= 1e-9 * b.abs() + 1e-15 * total, "{name}: face {f} area {a} vs {b}");
        if *b > 1e-12 * total {
            worst.area_rel = worst.area_rel.max(err / b);
        }
    }
    let total_rel = (total - o.surface_area_f64).abs() / o.surface_area_f64.abs().max(1e-300);
    assert!(total_rel <= 1e-9, "{name}: total area {total} vs {} (fsum of face areas)", o.surface_area_f64);
    worst.total_rel = worst.total_rel.max(total_rel);
    // pymeshlab's own total comes back rounded to float32.
    let pml = o.surface_area.expect("pymeshlab surface_area");
    assert!((total - pml).abs() <= 2e-7 * pml.abs(), "{name}: total area {total} vs pymeshlab {pml}");

    // Normals: open3d keeps degenerate faces, but they have zero area and add nothing either way.
    let n_area = vertex_normals(mesh, NormalWeighting::Area);
    let n_angle = vertex_normals(&clean, NormalWeighting::Angle);
    let ref_area = o.normals_area.as_ref().expect("open3d normals");
    let cond_area = normal_conditioning(mesh, NormalWeighting::Area);
    let cond_angle = normal_conditioning(&clean, NormalWeighting::Angle);
    for (label, ours, theirs, cond, w) in [
        ("area-weighted vs open3d", &n_area, ref_area, &cond_area, &mut worst.normal_area_rad),
        ("angle-weighted vs pymeshlab", &n_angle, &o.normals_angle, &cond_angle, &mut worst.normal_angle_rad),
    ] {
        for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
            let b = Vec3::new(b[0], b[1], b[2]);
            // Unreferenced vertices have no normal: both sides must say so (zero vector).
            if a.norm() == 0.0 || b.norm() < 0.5 {
                assert!(
                    a.norm() == 0.0 && b.norm() < 1e-12,
                    "{name}: vertex {i} {label}: one side has no normal ({a:?} vs {b:?})"
                );
                worst.skipped_normals += 1;
                continue;
            }
            // Ill-defined: the weighted face normals (nearly) cancel, the direction is rounding noise.
            if cond[i] < 1e-6 {
                worst.skipped_normals += 1;
                continue;
            }
            let e = angle_between(a, &b);
            assert!(e <= 1e-6, "{name}: vertex {i} {label}: angle {e:e} rad ({a:?} vs {b:?})");
            *w = w.max(e);
        }
    }

    // Topology (pymeshlab counts on its face list, i.e. without index-degenerate faces).
    let t = Topology::of(&clean);
    let pt = &o.topology;
    assert_eq!((pt.vertices_number, pt.faces_number), (clean.n_vertices(), clean.n_faces()), "{name}: pymeshlab sizes");
    assert_eq!(t.n_boundary_edges(), pt.boundary_edges, "{name}: boundary edges");
    assert_eq!(t.n_non_manifold_edges(), pt.non_two_manifold_edges, "{name}: non-manifold edges");
    assert_eq!(t.unreferenced.len(), pt.unreferenced_vertices, "{name}: unreferenced vertices");
    assert_eq!(topo_full.unreferenced.len(), pt.unreferenced_vertices, "{name}: unreferenced (with degenerate faces)");
    // Our components join faces that share a vertex; pymeshlab's join faces across edges. They agree
    // unless a bow-tie (non-manifold) vertex exists, where the vertex-graph count is the reference.
    assert_eq!(topo_full.n_components, o.vertex_graph_components, "{name}: components (vertex graph, scipy)");
    if pt.non_two_manifold_vertices == 0 {
        assert_eq!(t.n_components, pt.connected_components_number, "{name}: components (pymeshlab)");
    } else {
        assert!(pt.connected_components_number > t.n_components, "{name}: bow-tie should split pymeshlab's components");
    }
}

/// A face with a repeated index is still one face: its single edge must be counted once, so it does
/// not turn a manifold edge into a non-manifold one.
#[test]
fn index_degenerate_face_counts_its_edge_once() {
    let m = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2], [0, 0, 1]]).unwrap();
    let t = Topology::of(&m);
    let e01 = t.edges.iter().find(|e| (e.a, e.b) == (0, 1)).unwrap();
    assert_eq!(e01.faces, 2);
    assert_eq!(t.n_non_manifold_edges(), 0);
}
