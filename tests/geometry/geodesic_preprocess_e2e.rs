//! End to end: preprocess FAUST_r 000 (≈5k vertices) to a 2000-vertex artifact with 4 remeshings,
//! save it, load it back, and check its geodesics against fast marching on the full mesh.

use crate::common;

use neuromorph::geometry::geodesic::{distances_from_points, GeodesicMethod, GeodesicSolver};
use neuromorph::geometry::{normalize_official, total_area, OFFICIAL_TOTAL_AREA};
use neuromorph::mesh::io::read_mesh;
use neuromorph::preprocess::{preprocess_file, source_hash, PreprocessConfig, RemeshConfig, ShapeArtifact};

#[test]
#[cfg_attr(debug_assertions, ignore = "heavy: run with --release")]
fn faust_r_000_to_artifact_and_back() {
    let Some(shared) = common::shared_dir() else {
        return common::skip("../shared is missing");
    };
    let path = shared.join("data/faust_r/shapes/000.off");
    let cfg = PreprocessConfig {
        target_vertices: 2000,
        remeshings: RemeshConfig { count: 4, r_min: 200, r_max: None },
        seed: 7,
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let a = preprocess_file(&path, &cfg).unwrap();
    eprintln!("preprocess FAUST_r 000: {:.2} s", t0.elapsed().as_secs_f64());

    assert_eq!(a.name, "000");
    assert_eq!(a.source_hash, source_hash(&std::fs::read(&path).unwrap()));
    let full = read_mesh(&path).unwrap();
    assert_eq!(a.full_vertex_count, full.n_vertices());
    assert_eq!(a.sub.n_vertices(), 2000);
    // Sub vertices are the normalised full vertices, bit for bit (spec §1.2: not re-normalised).
    let (full_n, params) = normalize_official(&full, OFFICIAL_TOTAL_AREA).unwrap();
    assert_eq!(a.normalization, Some(params));
    for (k, &s) in a.samples.iter().enumerate() {
        assert_eq!(a.sub.vertices()[k], full_n.vertices()[s as usize]);
    }
    let area = total_area(&a.sub);
    assert!(area < OFFICIAL_TOTAL_AREA && area > 0.97 * OFFICIAL_TOTAL_AREA, "sub area {area}");
    assert_eq!(a.remeshings.len(), 4);
    for r in &a.remeshings {
        assert!((200..=2000).contains(&r.idx.len()), "{}", r.idx.len());
    }

    // Geodesics: finite, symmetric, diameter ≈ 1 at area 0.44, and close to fast marching on the
    // full-resolution mesh between the same vertices.
    let g = &a.geodesics;
    assert!(g.data.iter().all(|d| d.is_finite()));
    let diameter = g.max_finite();
    eprintln!("geodesic diameter of the sub-mesh: {diameter:.4}");
    assert!((0.8..1.4).contains(&diameter), "diameter {diameter}");
    let solver = GeodesicSolver::new(&full_n, GeodesicMethod::FastMarching).unwrap();
    let rows: Vec<usize> = (0..2000).step_by(200).collect();
    let fields = distances_from_points(&solver, &rows.iter().map(|&i| a.samples[i]).collect::<Vec<_>>()).unwrap();
    let (mut s, mut k) = (0.0, 0usize);
    for (r, &i) in rows.iter().enumerate() {
        for j in 0..2000 {
            let exact = fields[r][a.samples[j] as usize];
            if exact > 0.01 * diameter as f64 {
                s += (g.get(i, j) as f64 - exact).abs() / exact;
                k += 1;
            }
        }
    }
    let rel = s / k as f64;
    eprintln!("sub-mesh vs full-mesh geodesics between the same vertices: mean relative difference {rel:.4}");
    assert!(rel < 0.03, "{rel}");

    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("000.safetensors");
    a.save(&file).unwrap();
    let size = std::fs::metadata(&file).unwrap().len();
    eprintln!("artifact size: {:.1} MB", size as f64 / 1e6);
    let b = ShapeArtifact::load(&file).unwrap();
    assert_eq!(a, b);
    // The same input and config give the same bytes.
    let again = preprocess_file(&path, &cfg).unwrap();
    assert_eq!(again.to_bytes(&file).unwrap(), std::fs::read(&file).unwrap());
}
