//! Points drawn uniformly by area on a mesh surface, each with its face's unit normal: the point
//! clouds IGR trains on, and the samples of the D2 pose descriptor.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::math::Vec3;
use crate::mesh::Mesh;

use super::measures::face_cross;

/// Points on a surface with the unit normals of the faces they lie on.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSamples {
    /// Positions, `(n)`.
    pub points: Vec<Vec3>,
    /// Unit face normals, `(n)` (counter-clockwise faces: outward for outward-oriented meshes).
    pub normals: Vec<Vec3>,
}

/// `n` points uniform by area on `mesh` from `seed` (ChaCha8: the same on every platform).
/// A face is drawn with probability area / total area (inverse CDF over the cumulative areas),
/// then a point uniformly in it (r₁, r₂ uniform: weights 1 − √r₁, √r₁(1 − r₂), √r₁ r₂; Osada et
/// al. 2002). `None` when the mesh has no area.
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Option<SurfaceSamples> {
    let v = mesh.vertices();
    let crosses: Vec<Vec3> = (0..mesh.n_faces()).map(|f| face_cross(mesh, f)).collect();
    let mut cumulative = Vec::with_capacity(crosses.len());
    let mut total = 0.0;
    for c in &crosses {
        total += c.norm();
        cumulative.push(total);
    }
    if !(total > 0.0 && total.is_finite()) {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    for _ in 0..n {
        let u: f64 = rng.gen::<f64>() * total;
        // The first face whose cumulative area exceeds u; zero-area faces have empty intervals.
        let f = cumulative.partition_point(|&c| c <= u).min(crosses.len() - 1);
        let (r1, r2): (f64, f64) = (rng.gen(), rng.gen());
        let s = r1.sqrt();
        let [a, b, c] = mesh.faces()[f].map(|k| v[k as usize]);
        points.push(a * (1.0 - s) + b * (s * (1.0 - r2)) + c * (s * r2));
        normals.push(crosses[f] / crosses[f].norm());
    }
    Some(SurfaceSamples { points, normals })
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
