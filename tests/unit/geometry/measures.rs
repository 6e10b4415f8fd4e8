//! Unit tests of `src/geometry/measures.rs`.

use neuromorph::geometry::measures::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

#[test]
fn unit_right_triangle() {
    let m = Mesh::from_arrays(&[[0., 0., 0.], [2., 0., 0.], [0., 2., 0.]], &[[0, 1, 2]]).unwrap();
    assert_eq!(face_areas(&m), vec![2.0]);
    assert_eq!(face_normals(&m)[0], Vec3::z());
    assert!((centroid(&m) - Vec3::new(2. / 3., 2. / 3., 0.)).norm() < 1e-15);
    let b = bounding_box(&m).unwrap();
    assert_eq!(b.max, Vec3::new(2., 2., 0.));
}
