//! Unit tests of `src/geometry/geodesic/matrix.rs`.

use neuromorph::geometry::geodesic::matrix::*;

#[test]
fn symmetrize_clamp_restrict() {
    let mut m = DistanceMatrix { n: 3, data: vec![0.5, 1.0, f32::INFINITY, 3.0, 0.0, 2.0, f32::INFINITY, 4.0, 0.0] };
    m.symmetrize();
    assert_eq!(m.data, vec![0.0, 2.0, f32::INFINITY, 2.0, 0.0, 3.0, f32::INFINITY, 3.0, 0.0]);
    let c = m.clamped();
    assert_eq!(c.get(0, 2), 2.0);
    assert_eq!(c.get(1, 2), 3.0);
    let r = m.restrict(&[2, 1, 2]).unwrap();
    assert_eq!(r.data, vec![0.0, 3.0, 0.0, 3.0, 0.0, 3.0, 0.0, 3.0, 0.0]);
    assert!(m.restrict(&[3]).is_none());
    assert_eq!(m.max_finite(), 3.0);
}
