//! Accuracy of our geodesics against exact polyhedral geodesics (pygeodesic MMP) and against
//! potpourri3d's fast marching and heat method, on FAUST_r meshes (decimated fixtures and one
//! full-resolution shape) and on an icosphere (also against great circles).
//!
//! Error measure: mean over sources and vertices of |d − d_exact| / d_exact, excluding vertices
//! with d_exact < 1% of that source's largest exact distance (the relative error of the first
//! ring says little about a method and would dominate the mean).

use crate::common;
use crate::geodesic_support;

use std::path::Path;
use std::process::Command;

use geodesic_support::{great_circle, mean_rel_error, write_off};
use neuromorph::geometry::decimate::{decimate, DecimateOptions};
use neuromorph::geometry::geodesic::{
    distances_from_points, FastMarching, FastMarchingOptions, FrontModel, GeodesicMethod, GeodesicSolver,
};
use neuromorph::mesh::io::read_mesh;
use neuromorph::mesh::{Mesh, Topology};

const EXCLUDE_NEAR: f64 = 0.01;
const N_SOURCES: usize = 20;

struct Row {
    name: String,
    n: usize,
    fmm: f64,
    /// Our fast marching with the planar (Kimmel–Sethian) front, for the record.
    fmm_planar: f64,
    dijkstra: f64,
    pp3d_fmm: f64,
    pp3d_heat: f64,
    /// Only for the sphere: our FMM and the exact polyhedral distances against great circles.
    great_circle: Option<(f64, f64)>,
}

/// Drops unreferenced vertices (pygeodesic rejects them).
fn compact(mesh: &Mesh) -> Mesh {
    let t = Topology::of(mesh);
    if t.unreferenced.is_empty() {
        return mesh.clone();
    }
    let keep: Vec<u32> = (0..mesh.n_vertices() as u32).filter(|i| t.unreferenced.binary_search(i).is_err()).collect();
    mesh.restrict(&keep).unwrap()
}

fn field(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap_or(f64::INFINITY)).collect())
        .collect()
}

fn mean_over(fields: &[Vec<f64>], exact: &[Vec<f64>]) -> f64 {
    fields.iter().zip(exact).map(|(f, e)| mean_rel_error(f, e, EXCLUDE_NEAR)).sum::<f64>() / fields.len() as f64
}

fn compare(python: &Path, dir: &Path, name: &str, mesh: &Mesh, sphere: bool) -> Row {
    let mesh = compact(mesh);
    let n = mesh.n_vertices();
    let off = dir.join(format!("{name}.off"));
    write_off(&off, &mesh);
    let sources: Vec<u32> = (0..N_SOURCES).map(|k| (k * n / N_SOURCES) as u32).collect();
    let out = dir.join(format!("{name}.json"));
    let list = sources.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(",");
    let script = common::repo_root().join("tests/oracle/geodesic_oracle.py");
    let status = Command::new(python).arg(&script).arg(&off).arg(&list).arg(&out).status().unwrap();
    assert!(status.success(), "oracle failed on {name}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let exact = field(&json["exact"]);
    let fmm =
        distances_from_points(&GeodesicSolver::new(&mesh, GeodesicMethod::FastMarching).unwrap(), &sources).unwrap();
    let dij = distances_from_points(&GeodesicSolver::new(&mesh, GeodesicMethod::Dijkstra).unwrap(), &sources).unwrap();
    let planar_opts = FastMarchingOptions { front: FrontModel::Planar, ..Default::default() };
    let planar = GeodesicSolver::FastMarching(FastMarching::with_options(&mesh, planar_opts));
    let fmm_planar = mean_over(&distances_from_points(&planar, &sources).unwrap(), &exact);
    let great_circle = sphere.then(|| {
        let v = mesh.vertices();
        let gc: Vec<Vec<f64>> =
            sources.iter().map(|&s| v.iter().map(|p| great_circle(&v[s as usize], p)).collect()).collect();
        (mean_over(&fmm, &gc), mean_over(&exact, &gc))
    });
    Row {
        name: name.to_string(),
        n,
        fmm: mean_over(&fmm, &exact),
        fmm_planar,
        dijkstra: mean_over(&dij, &exact),
        pp3d_fmm: mean_over(&field(&json["pp3d_fmm"]), &exact),
        pp3d_heat: mean_over(&field(&json["pp3d_heat"]), &exact),
        great_circle,
    }
}

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn geodesics_match_exact_mmp() {
    let (Some(shared), Some(python)) = (common::shared_dir(), common::oracle_python()) else {
        return common::skip("../shared or the oracle python (NEUROMORPH_ORACLE_PYTHON) is missing");
    };
    let dir = tempfile::tempdir().unwrap();
    let parity = shared.join("fixtures/parity");
    let mut rows = Vec::new();
    for name in ["faust_000_n500", "faust_000_n1000", "faust_001_n1000", "faust_000_n2000", "faust_001_n2000"] {
        let mesh = read_mesh(&parity.join(format!("{name}.off"))).unwrap();
        rows.push(compare(&python, dir.path(), name, &mesh, false));
    }
    // FAUST_r 002 decimated here by our own decimator (a third shape beside the 000/001 fixtures).
    let s002 = read_mesh(&shared.join("data/faust_r/shapes/002.off")).unwrap();
    let d002 = decimate(&s002, &DecimateOptions { target_vertices: 2000, ..Default::default() }).unwrap();
    rows.push(compare(&python, dir.path(), "faust_002_n2000_ours", &d002.mesh, false));
    let full = read_mesh(&shared.join("data/faust_r/shapes/080.off")).unwrap();
    rows.push(compare(&python, dir.path(), "faust_r_080_full", &full, false));
    rows.push(compare(&python, dir.path(), "icosphere_l4", &common::icosphere(4), true));

    eprintln!("mean relative error vs exact MMP (pygeodesic), {N_SOURCES} sources, d_exact ≥ 1% of max:");
    eprintln!(
        "| mesh | vertices | ours FMM | ours FMM, planar front | ours Dijkstra | potpourri3d FMM | potpourri3d heat |"
    );
    eprintln!("|---|---|---|---|---|---|---|");
    for r in &rows {
        eprintln!(
            "| {} | {} | {:.3}% | {:.3}% | {:.3}% | {:.3}% | {:.3}% |",
            r.name,
            r.n,
            100.0 * r.fmm,
            100.0 * r.fmm_planar,
            100.0 * r.dijkstra,
            100.0 * r.pp3d_fmm,
            100.0 * r.pp3d_heat
        );
        if let Some((ours, exact)) = r.great_circle {
            eprintln!(
                "| {} vs great circles | | {:.3}% | | | exact MMP: {:.3}% | |",
                r.name,
                100.0 * ours,
                100.0 * exact
            );
        }
    }
    for r in &rows {
        assert!(r.fmm <= 0.015, "{}: FMM mean relative error {:.4} > 1.5%", r.name, r.fmm);
        assert!(r.fmm <= r.pp3d_fmm && r.fmm <= r.pp3d_heat, "{}: worse than potpourri3d", r.name);
        assert!(r.dijkstra > r.fmm, "{}: Dijkstra should be the worse method", r.name);
        if let Some((ours, _)) = r.great_circle {
            assert!(ours <= 0.015, "{}: vs great circles {ours}", r.name);
        }
    }
}
