//! Acceptance check of preprocessed FAUST_r artifacts. Every artifact of a folder is checked
//! against its raw mesh: 2000 vertices, a closed edge-manifold genus-0 sub-mesh whose vertices
//! are the normalised raw vertices `samples` bit for bit, valid remeshings, and a symmetric,
//! zero-diagonal, finite geodesic matrix.
//!
//! `NEUROMORPH_FAUST_ARTIFACTS=DIR` checks the artifacts in DIR (e.g. all 100 shapes made by
//! `neuromorph preprocess ../shared/data/faust_r/shapes --out DIR`); without it the test makes
//! three shapes with K = 8 remeshings itself.

use crate::common;

use std::path::{Path, PathBuf};

use neuromorph::math::Vec3;
use neuromorph::mesh::io::read_mesh;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::preprocess::ShapeArtifact;
use rayon::prelude::*;

const TARGET: usize = 2000;

/// Every check on one artifact; `Err` names the artifact and what is wrong.
fn check(path: &Path, shapes: &Path) -> Result<(), String> {
    let fail = |what: String| format!("{}: {what}", path.display());
    let a = ShapeArtifact::load(path).map_err(|e| e.to_string())?;
    let raw_path = shapes.join(format!("{}.off", a.name));
    let bytes = std::fs::read(&raw_path).map_err(|e| fail(format!("{}: {e}", raw_path.display())))?;
    if a.source_hash != blake3::hash(&bytes).to_hex().as_str() {
        return Err(fail(format!("source_hash does not match {}", raw_path.display())));
    }
    let raw = read_mesh(&raw_path).map_err(|e| fail(e.to_string()))?;

    // Sub-mesh: size, topology.
    let n = a.sub.n_vertices();
    if n != TARGET || a.params["target_vertices"] != TARGET {
        return Err(fail(format!("{n} vertices, params {}", a.params)));
    }
    let topo = Topology::of(&a.sub);
    if !topo.is_edge_manifold() || !topo.is_closed() || !topo.unreferenced.is_empty() {
        return Err(fail(format!(
            "sub-mesh not closed edge-manifold: {} boundary, {} non-manifold edges, {} unreferenced",
            topo.n_boundary_edges(),
            topo.n_non_manifold_edges(),
            topo.unreferenced.len()
        )));
    }
    if topo.genus(a.sub.n_faces()) != Some(0) {
        return Err(fail(format!("genus {:?}, {} components", topo.genus(a.sub.n_faces()), topo.n_components)));
    }

    // sub.vertices == normalise(raw)[samples], bit for bit, with the recorded normalisation.
    if a.full_vertex_count != raw.n_vertices() || a.samples.len() != n {
        return Err(fail(format!("full_vertex_count {} vs raw {}", a.full_vertex_count, raw.n_vertices())));
    }
    let p = a.normalization.as_ref().ok_or_else(|| fail("no normalization recorded".into()))?;
    let c = Vec3::new(p.center[0], p.center[1], p.center[2]);
    let mut seen = vec![false; raw.n_vertices()];
    for (k, &s) in a.samples.iter().enumerate() {
        let s = s as usize;
        if s >= raw.n_vertices() || std::mem::replace(&mut seen[s], true) {
            return Err(fail(format!("samples[{k}] = {s} out of range or repeated")));
        }
        let want = (raw.vertices()[s] - c) * p.scale;
        let got = a.sub.vertices()[k];
        if (0..3).any(|i| want[i].to_bits() != got[i].to_bits()) {
            return Err(fail(format!("sub.vertices[{k}] = {got:?} but normalised raw[{s}] = {want:?}")));
        }
    }

    // Remeshings: indices in range and ascending, faces use only listed vertices (all of them),
    // each a closed edge-manifold mesh.
    if a.remeshings.len() != a.params["remeshings"]["count"].as_u64().unwrap_or(0) as usize {
        return Err(fail(format!("{} remeshings, params {}", a.remeshings.len(), a.params)));
    }
    for (r, m) in a.remeshings.iter().enumerate() {
        let nk = m.idx.len();
        if nk < 3 || m.idx.iter().any(|&i| i as usize >= n) || m.idx.windows(2).any(|w| w[0] >= w[1]) {
            return Err(fail(format!("remesh.{r}.idx not ascending indices < {n}")));
        }
        if m.faces.iter().flatten().any(|&i| i as usize >= nk) {
            return Err(fail(format!("remesh.{r}.faces index past its {nk} vertices")));
        }
        let verts: Vec<Vec3> = m.idx.iter().map(|&i| a.sub.vertices()[i as usize]).collect();
        let mesh = Mesh::new(verts, m.faces.clone()).map_err(|e| fail(format!("remesh.{r}: {e}")))?;
        let t = Topology::of(&mesh);
        if !t.unreferenced.is_empty() || !t.is_edge_manifold() || !t.is_closed() || t.n_components != 1 {
            return Err(fail(format!(
                "remesh.{r} ({nk} vertices): {} unreferenced, {} boundary, {} non-manifold edges, {} components",
                t.unreferenced.len(),
                t.n_boundary_edges(),
                t.n_non_manifold_edges(),
                t.n_components
            )));
        }
    }

    // Geodesics: symmetric, zero diagonal, finite and positive off the diagonal (one component).
    let d = &a.geodesics;
    if d.n != n {
        return Err(fail(format!("geodesics {}x{}", d.n, d.n)));
    }
    for i in 0..n {
        if d.data[i * n + i] != 0.0 {
            return Err(fail(format!("D[{i}, {i}] = {}", d.data[i * n + i])));
        }
        for j in i + 1..n {
            let (x, y) = (d.data[i * n + j], d.data[j * n + i]);
            if x != y || !x.is_finite() || x <= 0.0 {
                return Err(fail(format!("D[{i}, {j}] = {x}, D[{j}, {i}] = {y}")));
            }
        }
    }
    Ok(())
}

fn artifacts_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "safetensors"))
        .collect();
    v.sort();
    v
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn every_faust_artifact_is_valid() {
    let Some(shared) = common::shared_dir() else {
        return common::skip("../shared (FAUST_r) not found");
    };
    let shapes = shared.join("data/faust_r/shapes");
    let tmp = tempfile::tempdir().unwrap();
    let dir = match std::env::var_os("NEUROMORPH_FAUST_ARTIFACTS") {
        Some(d) => PathBuf::from(d),
        None => {
            let out = tmp.path().join("artifacts");
            let o = std::process::Command::new(assert_cmd::cargo::cargo_bin("neuromorph"))
                .arg("preprocess")
                .arg(&shapes)
                .arg("--out")
                .arg(&out)
                .args(["--pattern", "0[0-2]0.off", "--vertices", "2000", "--remeshings", "8"])
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            out
        }
    };
    let files = artifacts_in(&dir);
    assert!(!files.is_empty(), "no artifacts in {}", dir.display());
    let errors: Vec<String> = files.par_iter().filter_map(|f| check(f, &shapes).err()).collect();
    eprintln!("checked {} artifacts in {}: {} failed", files.len(), dir.display(), errors.len());
    assert!(errors.is_empty(), "{} of {} artifacts failed:\n{}", errors.len(), files.len(), errors.join("\n"));
    if std::env::var_os("NEUROMORPH_FAUST_ARTIFACTS").is_none() {
        assert_eq!(files.len(), 3);
    }
}

/// The checks are not vacuous: a tampered artifact fails them.
#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn the_check_rejects_a_tampered_artifact() {
    let Some(shared) = common::shared_dir() else {
        return common::skip("../shared (FAUST_r) not found");
    };
    let shapes = shared.join("data/faust_r/shapes");
    let cfg = neuromorph::preprocess::PreprocessConfig {
        remeshings: neuromorph::preprocess::RemeshConfig { count: 2, r_min: 200, r_max: None },
        ..Default::default()
    };
    let a = neuromorph::preprocess::preprocess_file(&shapes.join("010.off"), &cfg).unwrap();
    let d = tempfile::tempdir().unwrap();
    let save = |a: &ShapeArtifact| {
        let p = d.path().join("010.safetensors");
        a.save(&p).unwrap();
        check(&p, &shapes)
    };
    save(&a).unwrap();
    let mut bad = a.clone();
    let (mut v, f) = bad.sub.clone().into_parts();
    v[17].x = f64::from_bits(v[17].x.to_bits() ^ 1);
    bad.sub = Mesh::new(v, f).unwrap();
    assert!(save(&bad).unwrap_err().contains("sub.vertices[17]"));
    let mut bad = a.clone();
    let n = bad.geodesics.n;
    bad.geodesics.data[3 * n + 5] += 1e-3;
    assert!(save(&bad).unwrap_err().contains("D[3, 5]"));
    let mut bad = a.clone();
    bad.remeshings[1].faces.pop();
    assert!(save(&bad).unwrap_err().contains("remesh.1"));
}
