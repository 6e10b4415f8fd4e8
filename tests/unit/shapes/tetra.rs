//! Unit tests of `src/shapes/tetra.rs`.

use neuromorph::geometry::measures::signed_volume;
use neuromorph::math::Vec3;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::shapes::tetra::*;

#[test]
fn sphere_is_closed_genus_zero_and_outward() {
    let out = polygonize(|p: &Vec3| p.norm() - 1.0, Vec3::repeat(-1.3), Vec3::repeat(1.3), 0.13);
    let mesh = Mesh::new(out.vertices, out.faces).unwrap();
    let topo = Topology::of(&mesh);
    assert!(topo.is_closed());
    assert_eq!(topo.n_components, 1);
    assert_eq!(topo.genus(mesh.n_faces()), Some(0));
    let vol = signed_volume(mesh.vertices(), mesh.faces());
    assert!((vol - 4.0 / 3.0 * std::f64::consts::PI).abs() < 0.1, "{vol}");
}

#[test]
fn torus_has_genus_one() {
    let f = |p: &Vec3| {
        let q = (p.x * p.x + p.z * p.z).sqrt() - 1.0;
        (q * q + p.y * p.y).sqrt() - 0.4
    };
    let out = polygonize(f, Vec3::new(-1.6, -0.6, -1.6), Vec3::new(1.6, 0.6, 1.6), 0.1);
    let mesh = Mesh::new(out.vertices, out.faces).unwrap();
    assert_eq!(Topology::of(&mesh).genus(mesh.n_faces()), Some(1));
}
