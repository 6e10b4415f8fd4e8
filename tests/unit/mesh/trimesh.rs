//! Unit tests of `src/mesh/trimesh.rs`.

use neuromorph::math::Vec3;
use neuromorph::mesh::trimesh::*;
use neuromorph::mesh::MeshError;

#[test]
fn rejects_out_of_range_and_nan() {
    let v = vec![Vec3::zeros(), Vec3::x(), Vec3::y()];
    assert!(matches!(
        Mesh::new(v.clone(), vec![[0, 1, 3]]),
        Err(MeshError::FaceIndexOutOfRange { face: 0, index: 3, .. })
    ));
    let mut bad = v.clone();
    bad[1].y = f64::NAN;
    assert!(matches!(Mesh::new(bad, vec![[0, 1, 2]]), Err(MeshError::NonFiniteCoordinate { vertex: 1, .. })));
    assert!(Mesh::new(v, vec![[0, 1, 2]]).is_ok());
}
