//! Unit tests of `src/geometry/surface_binding.rs`.

use neuromorph::geometry::surface_binding::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use rand::{Rng, SeedableRng};

fn brute_force_distance(p: Vec3, mesh: &Mesh) -> f64 {
    mesh.faces()
        .iter()
        .map(|&f| {
            let [a, b, c] = corners(mesh.vertices(), f);
            (p - closest_point_on_triangle(p, a, b, c).0).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

fn octahedron() -> Mesh {
    Mesh::from_arrays(
        &[[1., 0., 0.], [-1., 0., 0.], [0., 1., 0.], [0., -1., 0.], [0., 0., 1.], [0., 0., -1.]],
        &[[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]],
    )
    .unwrap()
}

#[test]
fn closest_point_matches_a_dense_search_of_the_triangle() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (a, b, c) = (Vec3::new(0., 0., 0.), Vec3::new(1., 0.2, 0.), Vec3::new(0.3, 0.9, 0.1));
    for _ in 0..200 {
        let p = Vec3::new(rng.gen_range(-1.0..2.0), rng.gen_range(-1.0..2.0), rng.gen_range(-1.0..1.0));
        let (x, w) = closest_point_on_triangle(p, a, b, c);
        assert!((a * w[0] + b * w[1] + c * w[2] - x).norm() < 1e-12);
        assert!(w.iter().all(|&t| (-1e-12..=1.0 + 1e-12).contains(&t)));
        let mut best = f64::INFINITY;
        for i in 0..=200 {
            for j in 0..=(200 - i) {
                let (u, v) = (i as f64 / 200.0, j as f64 / 200.0);
                best = best.min((p - (a * (1.0 - u - v) + b * u + c * v)).norm());
            }
        }
        let d = (p - x).norm();
        assert!(d <= best + 1e-12 && d > best - 0.01, "{d} vs dense {best}");
    }
}

#[test]
fn binding_finds_the_exact_closest_face_and_reproduces_the_points() {
    let mesh = octahedron();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let pts: Vec<Vec3> = (0..300)
        .map(|_| Vec3::new(rng.gen_range(-1.2..1.2), rng.gen_range(-1.2..1.2), rng.gen_range(-1.2..1.2)))
        .collect();
    let b = bind_to_surface(&pts, &mesh).unwrap();
    for (p, bd) in pts.iter().zip(&b.bound) {
        let [x, y, z] = corners(mesh.vertices(), mesh.faces()[bd.face as usize]);
        let d = (p - closest_point_on_triangle(*p, x, y, z).0).norm();
        assert!((d - brute_force_distance(*p, &mesh)).abs() < 1e-12);
    }
    let back = b.apply(mesh.vertices());
    let worst = pts.iter().zip(&back).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-12, "undeformed mesh moves points by {worst}");
}

#[test]
fn a_rigid_motion_of_the_mesh_moves_the_points_rigidly() {
    let mesh = octahedron();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let pts: Vec<Vec3> = (0..200)
        .map(|_| Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0)))
        .collect();
    let b = bind_to_surface(&pts, &mesh).unwrap();
    let r = nalgebra::Rotation3::from_euler_angles(0.7, -1.1, 2.3);
    let t = Vec3::new(3.0, -2.0, 0.5);
    let moved: Vec<Vec3> = mesh.vertices().iter().map(|v| r * v + t).collect();
    let got = b.apply(&moved);
    let worst = pts.iter().zip(&got).map(|(p, q)| (r * p + t - q).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-12, "rigid motion error {worst}");
}

#[test]
fn degenerate_faces_are_never_chosen() {
    let mesh = Mesh::from_arrays(
        &[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0.5, 0.5, 0.]],
        &[[0, 1, 2], [1, 3, 2]], // the second is a zero-area sliver on the hypotenuse
    )
    .unwrap();
    let b = bind_to_surface(&[Vec3::new(0.6, 0.6, 0.1)], &mesh).unwrap();
    assert_eq!(b.bound[0].face, 0);
    let flat = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]], &[[0, 1, 2]]).unwrap();
    assert_eq!(bind_to_surface(&[Vec3::zeros()], &flat).unwrap_err(), BindError::NoFaces);
}
