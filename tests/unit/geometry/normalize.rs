//! Unit tests of `src/geometry/normalize.rs`.

use neuromorph::geometry::measures::{centroid, total_area};
use neuromorph::geometry::normalize::*;
use neuromorph::mesh::{Mesh, MeshError};

#[test]
fn reaches_target_area_and_zero_mean() {
    let m = Mesh::from_arrays(&[[1., 1., 1.], [4., 1., 1.], [1., 5., 1.]], &[[0, 1, 2]]).unwrap();
    let (n, p) = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap();
    assert!((total_area(&n) - 0.44).abs() < 1e-12);
    assert!(centroid(&n).norm() < 1e-12);
    assert!((p.scale - (0.44f64 / 6.0).sqrt()).abs() < 1e-12);
    // Idempotent, as the official code relies on re-normalising sub-meshes.
    let (n2, _) = normalize_official(&n, OFFICIAL_TOTAL_AREA).unwrap();
    for (a, b) in n.vertices().iter().zip(n2.vertices()) {
        assert!((a - b).norm() < 1e-12);
    }
}

#[test]
fn refuses_meshes_without_a_usable_area() {
    let tri = |s: f64| Mesh::from_arrays(&[[0., 0., 0.], [s, 0., 0.], [0., s, 0.]], &[[0, 1, 2]]).unwrap();
    let flat = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]], &[[0, 1, 2]]).unwrap();
    let points = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.]], &[]).unwrap();
    for (what, m) in
        [("collinear", flat), ("no faces", points), ("area overflows", tri(1e300)), ("area underflows", tri(1e-300))]
    {
        let e = normalize_official(&m, OFFICIAL_TOTAL_AREA).unwrap_err();
        assert!(matches!(e, MeshError::NoArea { .. }), "{what}: {e}");
        assert!(e.to_string().starts_with("degenerate mesh"), "{what}: {e}");
    }
    assert!(normalize_official(&tri(1e300), 1.0).unwrap_err().to_string().contains("too large"));
    assert!(normalize_official(&tri(1e30), OFFICIAL_TOTAL_AREA).is_ok());
}
