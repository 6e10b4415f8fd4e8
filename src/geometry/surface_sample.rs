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
