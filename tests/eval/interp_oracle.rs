//! Interpolation metrics against independent libraries (`tests/oracle/interp_oracle.py`):
//! symmetric and one-sided Chamfer vs open3d `compute_point_cloud_distance` on real mesh pairs,
//! per-face Jacobian singular values vs libigl `grad(V, F)` applied to smoothly, non-rigidly
//! deformed real meshes.

use crate::common;

use std::path::Path;
use std::process::Command;

use neuromorph::eval::interpolation::{
    chamfer_one_sided, chamfer_symmetric, jacobian_singular_values, mips_energy_per_triangle,
};
use neuromorph::geometry::{bounding_box, centroid};
use neuromorph::math::Vec3;
use neuromorph::mesh::io::read_mesh;
use neuromorph::mesh::Mesh;

#[derive(serde::Deserialize)]
struct OracleOut {
    chamfer: Vec<ChamferRef>,
    jacobian: Vec<JacobianRef>,
}
#[derive(serde::Deserialize)]
struct ChamferRef {
    a_to_b: f64,
    b_to_a: f64,
    symmetric: f64,
}
#[derive(serde::Deserialize)]
struct JacobianRef {
    singular_values: Vec<[f64; 3]>,
}

fn rows(p: &[Vec3]) -> Vec<[f64; 3]> {
    p.iter().map(|v| [v.x, v.y, v.z]).collect()
}

/// A smooth non-rigid map in the mesh's own scale: bends, shears and stretches by up to ~10 %.
fn deform(m: &Mesh) -> Vec<Vec3> {
    let c = centroid(m);
    let s = bounding_box(m).map_or(1.0, |b| b.diagonal());
    m.vertices()
        .iter()
        .map(|v| {
            let y = (v - c) / s;
            let d = Vec3::new(
                0.06 * (3.0 * y.y + 0.5).sin() + 0.1 * y.x,
                0.05 * y.x * y.z * 4.0 - 0.04 * y.y,
                0.04 * (2.5 * y.x).cos() * y.y + 0.08 * y.z * y.z,
            );
            v + s * d
        })
        .collect()
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn chamfer_and_jacobians_match_open3d_and_libigl() {
    let Some(python) = common::oracle_python() else {
        return common::skip("oracle python (NEUROMORPH_ORACLE_PYTHON or .venv-oracle) not found");
    };
    let Some(shared) = common::shared_dir() else {
        return common::skip("../shared (real meshes) not found");
    };
    let data = shared.join("data");
    let load = |rel: &str| read_mesh(&data.join(rel)).unwrap_or_else(|e| panic!("{e}"));
    let smal_train = first_offs(&data.join("smal_r/shapes_train"), 2);
    let smal_test = first_offs(&data.join("smal_r/shapes_test"), 1);
    let pairs: Vec<(String, Mesh, Mesh)> = vec![
        ("faust_r 000-001".into(), load("faust_r/shapes/000.off"), load("faust_r/shapes/001.off")),
        ("faust_r 080-095".into(), load("faust_r/shapes/080.off"), load("faust_r/shapes/095.off")),
        ("smal_r train 0-1".into(), read(&smal_train[0]), read(&smal_train[1])),
        ("smal_r test 0 - faust_r 010".into(), read(&smal_test[0]), load("faust_r/shapes/010.off")),
        ("camel 01-02".into(), load("camel_gallop/camel-gallop-01.off"), load("camel_gallop/camel-gallop-02.off")),
        ("camel 03-08".into(), load("camel_gallop/camel-gallop-03.off"), load("camel_gallop/camel-gallop-08.off")),
    ];
    let jac_meshes: Vec<(String, Mesh)> = vec![
        ("faust_r 000".into(), load("faust_r/shapes/000.off")),
        ("smal_r test 0".into(), read(&smal_test[0])),
        ("camel 01".into(), load("camel_gallop/camel-gallop-01.off")),
    ];
    let deformed: Vec<Vec<Vec3>> = jac_meshes.iter().map(|(_, m)| deform(m)).collect();

    let job = serde_json::json!({
        "chamfer": pairs.iter().map(|(_, a, b)| serde_json::json!({"a": rows(a.vertices()), "b": rows(b.vertices())})).collect::<Vec<_>>(),
        "jacobian": jac_meshes.iter().zip(&deformed).map(|((_, m), u)| serde_json::json!({
            "V": rows(m.vertices()), "F": m.faces(), "U": rows(u)})).collect::<Vec<_>>(),
    });
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("job.json");
    std::fs::write(&input, serde_json::to_vec(&job).unwrap()).unwrap();
    let script = common::repo_root().join("tests/oracle/interp_oracle.py");
    let out = Command::new(&python).arg(&script).arg(&input).output().expect("run interp_oracle.py");
    assert!(out.status.success(), "interp_oracle.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let oracle: OracleOut = serde_json::from_slice(&out.stdout).expect("parse oracle JSON");

    let mut worst_chamfer = 0f64;
    for ((name, a, b), r) in pairs.iter().zip(&oracle.chamfer) {
        let (ab, ba) = (
            chamfer_one_sided(a.vertices(), b.vertices()).unwrap(),
            chamfer_one_sided(b.vertices(), a.vertices()).unwrap(),
        );
        let sym = chamfer_symmetric(a.vertices(), b.vertices()).unwrap();
        for (what, ours, theirs) in [("a->b", ab, r.a_to_b), ("b->a", ba, r.b_to_a), ("symmetric", sym, r.symmetric)] {
            let e = (ours - theirs).abs();
            assert!(e <= 1e-6, "{name} {what}: {ours} vs open3d {theirs}");
            worst_chamfer = worst_chamfer.max(e);
        }
        assert!(r.a_to_b > 0.0 && r.b_to_a > 0.0, "{name}: a pair of different shapes has positive distances");
    }

    let (mut worst_sv, mut worst_s3, mut n_faces) = (0f64, 0f64, 0usize);
    let mut max_anisotropy = 0f64;
    for (((name, m), u), r) in jac_meshes.iter().zip(&deformed).zip(&oracle.jacobian) {
        let ours = jacobian_singular_values(m, u).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(ours.len(), r.singular_values.len());
        for (f, (s, t)) in ours.iter().zip(&r.singular_values).enumerate() {
            let e = ((s[0] - t[0]).abs() / t[0]).max((s[1] - t[1]).abs() / t[1]);
            assert!(e <= 1e-8, "{name} face {f}: {s:?} vs libigl {t:?}");
            worst_sv = worst_sv.max(e);
            worst_s3 = worst_s3.max(t[2] / t[0]);
        }
        n_faces += ours.len();
        let mips = mips_energy_per_triangle(m, u).unwrap();
        max_anisotropy = mips.iter().cloned().fold(max_anisotropy, f64::max);
    }
    // The map must really be non-rigid and non-conformal somewhere, or the comparison is weak.
    assert!(max_anisotropy > 2.01, "deformation is too close to a similarity (max MIPS {max_anisotropy})");
    println!(
        "interp oracle: {} Chamfer pairs, worst abs err {worst_chamfer:.2e} (open3d); {} meshes / {n_faces} faces, \
         worst singular-value rel err {worst_sv:.2e} (libigl grad), libigl s3/s1 <= {worst_s3:.1e}, max MIPS {max_anisotropy:.3}",
        pairs.len(),
        jac_meshes.len()
    );
}

fn first_offs(dir: &Path, n: usize) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "off"))
        .collect();
    v.sort();
    assert!(v.len() >= n, "{}: fewer than {n} OFF files", dir.display());
    v.truncate(n);
    v
}

fn read(p: &Path) -> Mesh {
    read_mesh(p).unwrap_or_else(|e| panic!("{e}"))
}
