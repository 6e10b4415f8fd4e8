//! Unit tests of `src/preprocess/shape.rs`.

use neuromorph::geometry::decimate::DecimateError;
use neuromorph::geometry::geodesic::GeodesicMethod;
use neuromorph::geometry::total_area;
use neuromorph::geometry::{normalize_official, OFFICIAL_TOTAL_AREA};
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use neuromorph::preprocess::config::PreprocessConfig;
use neuromorph::preprocess::error::PreprocessError;
use neuromorph::preprocess::shape::*;

/// A closed UV sphere-like mesh (latitude/longitude grid with poles), radius 1.
fn uv_sphere(rings: usize, segments: usize) -> Mesh {
    let mut v = vec![Vec3::new(0.0, 0.0, 1.0)];
    for i in 1..rings {
        let th = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let ph = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            v.push(Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    v.push(Vec3::new(0.0, 0.0, -1.0));
    let s = segments as u32;
    let south = v.len() as u32 - 1;
    let id = |i: u32, j: u32| 1 + (i - 1) * s + (j % s);
    let mut f = Vec::new();
    for j in 0..s {
        f.push([0, id(1, j), id(1, j + 1)]);
        f.push([south, id(rings as u32 - 1, j + 1), id(rings as u32 - 1, j)]);
    }
    for i in 1..rings as u32 - 1 {
        for j in 0..s {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(v, f).unwrap()
}

fn small_cfg(target: usize, count: usize) -> PreprocessConfig {
    PreprocessConfig {
        target_vertices: target,
        remeshings: neuromorph::preprocess::RemeshConfig { count, r_min: 20, r_max: None },
        ..Default::default()
    }
}

#[test]
fn pipeline_on_a_sphere() {
    let m = uv_sphere(16, 24);
    let a = preprocess_shape(&m, &small_cfg(120, 3)).unwrap();
    assert_eq!(a.sub.n_vertices(), 120);
    assert_eq!(a.full_vertex_count, m.n_vertices());
    assert!(a.normalization.is_some());
    // Sub vertices are normalised full vertices, exactly.
    let (full, _) = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap();
    for (k, &s) in a.samples.iter().enumerate() {
        assert_eq!(a.sub.vertices()[k], full.vertices()[s as usize]);
    }
    assert!(total_area(&a.sub) < OFFICIAL_TOTAL_AREA && total_area(&a.sub) > 0.3);
    assert_eq!(a.remeshings.len(), 3);
    for r in &a.remeshings {
        assert!(r.idx.len() >= 20 && r.idx.len() <= 120);
    }
    assert_eq!(a.geodesics.n, 120);
    assert!(a.geodesics.data.iter().all(|d| d.is_finite()));
    assert_eq!(a.params["geodesic"], "fast_marching");
    // Deterministic.
    assert_eq!(a, preprocess_shape(&m, &small_cfg(120, 3)).unwrap());
}

#[test]
fn bad_inputs_are_one_line_errors_or_handled() {
    let cfg = small_cfg(50, 2);
    // Tiny: a single triangle, or only degenerate faces.
    let tri = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2]]).unwrap();
    let e = preprocess_shape(&tri, &cfg).unwrap_err();
    assert!(matches!(e, PreprocessError::TooSmall { .. }), "{e}");
    let degen =
        Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [1., 1., 1.]], &[[0, 1, 1], [2, 2, 3]]).unwrap();
    assert!(matches!(preprocess_shape(&degen, &cfg).unwrap_err(), PreprocessError::TooSmall { .. }));
    // Non-manifold: a fin on one edge of a sphere.
    let m = uv_sphere(8, 10);
    let (mut v, mut f) = m.clone().into_parts();
    v.push(Vec3::new(3.0, 3.0, 3.0));
    let [a, b, _] = f[0];
    f.push([a, b, v.len() as u32 - 1]);
    let fin = Mesh::new(v, f).unwrap();
    let e = preprocess_shape(&fin, &cfg).unwrap_err();
    assert!(matches!(e, PreprocessError::Decimate(DecimateError::NonManifoldEdge { .. })), "{e}");
    assert!(!e.to_string().contains('\n'), "{e}");
    // Two components: kept, with infinite cross distances.
    let (v1, f1) = uv_sphere(8, 10).into_parts();
    let n1 = v1.len() as u32;
    let mut v2: Vec<Vec3> = v1.iter().map(|p| p + Vec3::new(5.0, 0.0, 0.0)).collect();
    let mut v = v1;
    v.append(&mut v2);
    let mut f = f1.clone();
    f.extend(f1.iter().map(|t| [t[0] + n1, t[1] + n1, t[2] + n1]));
    let two = Mesh::new(v, f).unwrap();
    let a = preprocess_shape(&two, &small_cfg(100, 1)).unwrap();
    assert!(a.geodesics.data.iter().any(|d| d.is_infinite()));
    assert!(a.geodesics.clamped().data.iter().all(|d| d.is_finite()));
    // Smaller than the target and than r_min: kept whole, identity remeshings.
    let small = uv_sphere(4, 5);
    let a = preprocess_shape(&small, &PreprocessConfig { geodesic: GeodesicMethod::Dijkstra, ..Default::default() })
        .unwrap();
    assert_eq!(a.sub.n_vertices(), small.n_vertices());
    assert_eq!(a.remeshings.len(), 64);
    assert!(a.remeshings.iter().all(|r| r.idx.len() == small.n_vertices()));
    // Config errors.
    let bad = PreprocessConfig { target_vertices: 2, ..Default::default() };
    assert!(matches!(preprocess_shape(&small, &bad).unwrap_err(), PreprocessError::InvalidConfig { .. }));
}
