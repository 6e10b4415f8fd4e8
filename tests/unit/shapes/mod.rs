//! Unit tests of `src/shapes/mod.rs`.

mod implicit;
mod skeleton;
mod tetra;

use neuromorph::geometry::edge_collapse::ShortestEdge;
use neuromorph::geometry::edit_mesh::EditMesh;
use neuromorph::geometry::measures::triangle_min_angle;
use neuromorph::math::Vec3;
use neuromorph::mesh::{Mesh, Topology};
use neuromorph::shapes::implicit::{Part, Primitive};

#[test]
fn decimated_sphere_hits_the_target_stays_on_the_surface_and_is_well_shaped() {
    let body = neuromorph::shapes::implicit::Body {
        parts: vec![Part {
            primitive: Primitive::Ellipsoid { center: Vec3::zeros(), radii: Vec3::repeat(1.0) },
            joint: 0,
        }],
        blend: 0.0,
    };
    let fine = neuromorph::shapes::tetra::polygonize(|p| body.value(p), Vec3::repeat(-1.2), Vec3::repeat(1.2), 0.06);
    let n_fine = fine.vertices.len();
    assert!(n_fine > 3000, "{n_fine}");
    let project = |p: &Vec3| body.project(p, 1e-5);
    let mut em = EditMesh::new(fine.vertices, fine.faces);
    ShortestEdge { project, max_edge: 0.5 }.decimate(&mut em, 600);
    for _ in 0..5 {
        em.flip_pass();
        em.relax(0.5, project);
    }
    let (pos, faces) = em.into_arrays();
    assert_eq!(pos.len(), 600);
    let mesh = Mesh::new(pos, faces).unwrap();
    let topo = Topology::of(&mesh);
    assert!(topo.is_closed());
    assert_eq!(topo.genus(mesh.n_faces()), Some(0));
    assert!(mesh.vertices().iter().all(|p| (p.norm() - 1.0).abs() < 1e-6));
    let worst = (0..mesh.n_faces()).map(|f| {
        let [a, b, c] = mesh.triangle(f);
        triangle_min_angle(&a, &b, &c)
    });
    let worst = worst.fold(f64::INFINITY, f64::min).to_degrees();
    assert!(worst > 20.0, "smallest angle {worst}");
}
