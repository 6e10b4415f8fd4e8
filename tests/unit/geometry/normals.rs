//! Unit tests of `src/geometry/normals.rs`.

use neuromorph::geometry::normals::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use NormalWeighting as Weighting;

#[test]
fn flat_patch_normals_point_up() {
    let m =
        Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]], &[[0, 1, 2], [0, 2, 3]]).unwrap();
    for w in [Weighting::Area, Weighting::Angle, Weighting::Uniform] {
        for n in vertex_normals(&m, w) {
            assert!((n - Vec3::z()).norm() < 1e-12);
        }
    }
    let v = m.vertices_f32();
    for n in vertex_normals_neuromorph(&v, m.faces()) {
        assert!((n[2] - 1.0).abs() < 1e-6);
    }
}
