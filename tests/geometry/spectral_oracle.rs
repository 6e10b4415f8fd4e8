//! The cotangent Laplacian, lumped mass and first 100 eigenvalues against an independent
//! numpy/scipy implementation (`tests/oracle/spectral_oracle.py`: its own L and M from the mesh
//! file, `eigsh(L, k=100, M=M, sigma=-1e-8, which='LM')`), on two FAUST_r shapes and an
//! icosphere; plus the Rust eigenvectors' residuals and M-orthonormality, checked here directly.

use crate::common;

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use neuromorph::geometry::spectral::{cotangent_laplacian, laplace_eigen, EigenOptions};
use neuromorph::mesh::io::{read_mesh, write_mesh};
use neuromorph::mesh::Mesh;

const K: usize = 100;

fn dump(mesh: &Mesh, dir: &Path, name: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let op = cotangent_laplacian(mesh);
    let (l, m) = (dir.join(format!("{name}_L.txt")), dir.join(format!("{name}_M.txt")));
    let mut w = std::io::BufWriter::new(std::fs::File::create(&l).unwrap());
    for i in 0..op.stiffness.n() {
        let (c, v) = op.stiffness.row(i);
        for (&j, &a) in c.iter().zip(v) {
            writeln!(w, "{i} {j} {a:e}").unwrap();
        }
    }
    drop(w);
    let text: String = op.mass.iter().map(|x| format!("{x:e}\n")).collect();
    std::fs::write(&m, text).unwrap();
    (l, m)
}

fn check(py: &Path, mesh_path: &Path, dir: &Path, name: &str) {
    let mesh = read_mesh(mesh_path).unwrap();
    let (l, m) = dump(&mesh, dir, name);
    let t0 = Instant::now();
    let e = laplace_eigen(&mesh, &EigenOptions::with_k(K)).unwrap();
    let rust_s = t0.elapsed().as_secs_f64();
    let out = dir.join(format!("{name}.json"));
    let script = common::repo_root().join("tests/oracle/spectral_oracle.py");
    let st =
        Command::new(py).arg(&script).arg(mesh_path).arg(&l).arg(&m).arg(K.to_string()).arg(&out).status().unwrap();
    assert!(st.success(), "oracle failed on {name}");
    let res: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let f = |k: &str| res[k].as_f64().unwrap();
    let scipy: Vec<f64> = res["eigenvalues"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();

    // The matrices: entries as printed (%e: 7 significant digits) against numpy's own.
    assert!(f("l_max_abs_diff") <= 1e-6 * f("l_max_abs"), "{name}: L differs: {res}");
    assert!(f("m_max_rel_diff") <= 1e-6, "{name}: M differs: {res}");

    // λ₀ ≈ 0 absolutely; the others relatively.
    let scale = e.values[1];
    assert!(e.values[0].abs() <= 1e-9 * scale, "{name}: λ0 = {}", e.values[0]);
    assert!(scipy[0].abs() <= 1e-6 * scale, "{name}: scipy λ0 = {}", scipy[0]);
    let worst = (1..K).map(|i| (e.values[i] - scipy[i]).abs() / scipy[i]).fold(0.0, f64::max);
    assert!(worst <= 1e-6, "{name}: eigenvalues differ by {worst:e} (relative)");

    // Residuals and M-orthonormality of the Rust eigenvectors, computed here.
    let op = cotangent_laplacian(&mesh);
    let n = mesh.n_vertices();
    let norm_l = op.stiffness.norm_inf();
    let mut worst_res = 0.0f64;
    let mut lv = vec![0.0; n];
    for j in 0..K {
        let v = e.vector(j);
        op.stiffness.mul_vec(v, &mut lv);
        let r = (0..n).map(|i| (lv[i] - e.values[j] * op.mass[i] * v[i]).powi(2)).sum::<f64>().sqrt();
        let vn = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        worst_res = worst_res.max(r / (norm_l * vn));
    }
    let mut worst_orth = 0.0f64;
    for a in 0..K {
        for b in a..K {
            let d: f64 = (0..n).map(|i| op.mass[i] * e.vector(a)[i] * e.vector(b)[i]).sum();
            worst_orth = worst_orth.max((d - if a == b { 1.0 } else { 0.0 }).abs());
        }
    }
    assert!(worst_res <= 1e-10, "{name}: residual {worst_res:e}");
    assert!(worst_orth <= 1e-10, "{name}: M-orthonormality error {worst_orth:e}");
    println!(
        "{name}: {n} vertices, λ1 {:.6}, λ99 {:.4}; eigenvalues vs scipy: worst relative {worst:.2e}; residual {worst_res:.1e}, \
         orthonormality {worst_orth:.1e}; Rust {rust_s:.2} s (Krylov {}, factor nnz {}), scipy {:.2} s",
        e.values[1],
        e.values[K - 1],
        e.stats.krylov_dim,
        e.stats.factor_nnz,
        f("cpu_s")
    );
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn laplacian_and_spectrum_match_scipy() {
    let Some(py) = common::oracle_python() else { return common::skip("oracle python not found") };
    let tmp = tempfile::tempdir().unwrap();
    let sphere = tmp.path().join("icosphere4.off");
    write_mesh(&sphere, &common::icosphere(4)).unwrap();
    check(&py, &sphere, tmp.path(), "icosphere4");
    let Some(shared) = common::shared_dir() else { return common::skip("../shared not found (FAUST_r part)") };
    for s in ["080", "091"] {
        let p = shared.join(format!("data/faust_r/shapes/{s}.off"));
        if !p.is_file() {
            return common::skip(&format!("{} missing", p.display()));
        }
        check(&py, &p, tmp.path(), s);
    }
}
