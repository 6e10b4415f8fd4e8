//! Unit tests of `src/geometry/decimate/quadric.rs`.

use neuromorph::geometry::decimate::quadric::*;
use neuromorph::math::Vec3;

#[test]
fn plane_quadric_is_weighted_squared_distance() {
    let n = Vec3::new(1.0, 2.0, -2.0) / 3.0;
    let q = Quadric::plane(n, Vec3::new(0.5, 0.0, 1.0), 2.0);
    let p = Vec3::new(0.3, -1.2, 4.0);
    let dist = n.dot(&(p - Vec3::new(0.5, 0.0, 1.0)));
    assert!((q.eval(&p) - 2.0 * dist * dist).abs() < 1e-12);
    // Sum of two orthogonal planes through the origin: squared distance to their line.
    let s = Quadric::plane(Vec3::x(), Vec3::zeros(), 1.0).sum(&Quadric::plane(Vec3::y(), Vec3::zeros(), 1.0));
    assert!((s.eval(&Vec3::new(3.0, 4.0, 7.0)) - 25.0).abs() < 1e-12);
}
