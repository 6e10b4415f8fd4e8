//! Unit tests of `src/geometry/transform.rs`.

use neuromorph::geometry::transform::*;
use neuromorph::math::{Mat3, Vec3};
use neuromorph::mesh::Mesh;

#[test]
fn y_rotation_matches_official_layout_and_is_rigid() {
    let r = rotation_about_axis(Axis::Y, 0.3);
    let (s, c) = 0.3f64.sin_cos();
    assert_eq!(r[(0, 2)], -s);
    assert_eq!(r[(2, 0)], s);
    assert_eq!(r[(0, 0)], c);
    assert!((r * r.transpose() - Mat3::identity()).norm() < 1e-15);
    assert!((r.determinant() - 1.0).abs() < 1e-15);
    // Row-vector convention: x-axis (1,0,0)·R = first row of R.
    let m = Mesh::from_arrays(&[[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]], &[[0, 1, 2]]).unwrap();
    let m2 = rotate_about_axis(&m, Axis::Y, 0.3).unwrap();
    assert!((m2.vertices()[0] - Vec3::new(c, 0.0, -s)).norm() < 1e-15);
}
