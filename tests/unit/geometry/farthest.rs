//! Unit tests of `src/geometry/farthest.rs`.

use neuromorph::geometry::farthest::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

#[test]
fn spreads_over_a_line_and_never_repeats() {
    let v: Vec<Vec3> = (0..11).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect();
    let m = Mesh::new(v.clone(), vec![[0u32, 1, 2]]).unwrap();
    assert_eq!(farthest_vertices(&m, 3), vec![0, 10, 5]);
    assert_eq!(farthest_vertices(&m, 20).len(), 11);
    assert_eq!(farthest_points(&v, 3, 5), vec![5, 0, 10]);
    // Duplicates: every index once, however many points coincide.
    let dup = vec![Vec3::zeros(); 4];
    let mut s = farthest_points(&dup, 4, 0);
    s.sort();
    assert_eq!(s, vec![0, 1, 2, 3]);
}
