//! Unit tests of `src/geometry/surface_sample.rs`.

use neuromorph::geometry::surface_sample::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

#[test]
fn samples_lie_on_the_faces_in_proportion_to_their_area() {
    // Two triangles in z = 0 and x = 5 with areas 1 and 3.
    let mesh = Mesh::from_arrays(
        &[[0., 0., 0.], [2., 0., 0.], [0., 1., 0.], [5., 0., 0.], [5., 3., 0.], [5., 0., 2.]],
        &[[0, 1, 2], [3, 4, 5]],
    )
    .unwrap();
    let s = sample_surface(&mesh, 40_000, 3).unwrap();
    let on_first = s.points.iter().filter(|p| p.x < 4.0).count() as f64 / 40_000.0;
    assert!((on_first - 0.25).abs() < 0.01, "{on_first}");
    for (p, n) in s.points.iter().zip(&s.normals) {
        assert!((n.norm() - 1.0).abs() < 1e-12);
        if p.x < 4.0 {
            assert!(p.z == 0.0 && p.x >= 0.0 && p.y >= 0.0 && p.x / 2.0 + p.y <= 1.0 + 1e-12);
            assert_eq!(*n, Vec3::new(0., 0., 1.));
        } else {
            assert!((p.x - 5.0).abs() < 1e-12 && p.y / 3.0 + p.z / 2.0 <= 1.0 + 1e-12);
        }
    }
    // Seeded: same seed, same points; another seed, others.
    assert_eq!(sample_surface(&mesh, 100, 3).unwrap().points, s.points[..100]);
    assert_ne!(sample_surface(&mesh, 100, 4).unwrap().points, s.points[..100]);
    let flat = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]], &[[0, 1, 2]]).unwrap();
    assert!(sample_surface(&flat, 10, 0).is_none());
}
