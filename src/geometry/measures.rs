//! Per-triangle, per-face and whole-mesh measures: the crate's one place for triangle areas,
//! normals, angles and enclosed volumes.

use crate::math::Vec3;
use crate::mesh::Mesh;

/// Twice-area vector of the triangle `(a, b, c)`: `(b − a) × (c − a)` (counter-clockwise: outward).
#[inline]
pub fn triangle_cross(a: &Vec3, b: &Vec3, c: &Vec3) -> Vec3 {
    (b - a).cross(&(c - a))
}

/// Smallest interior angle of the triangle `(a, b, c)`, radians (0 for a degenerate one).
pub fn triangle_min_angle(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    let ang = |p: &Vec3, q: &Vec3, r: &Vec3| {
        let (u, v) = (q - p, r - p);
        let (lu, lv) = (u.norm(), v.norm());
        if lu == 0.0 || lv == 0.0 {
            0.0
        } else {
            (u.dot(&v) / (lu * lv)).clamp(-1.0, 1.0).acos()
        }
    };
    ang(a, b, c).min(ang(b, c, a)).min(ang(c, a, b))
}

/// Twice-area vector of face `f`: `(v1 − v0) × (v2 − v0)`.
pub fn face_cross(mesh: &Mesh, f: usize) -> Vec3 {
    let [a, b, c] = mesh.triangle(f);
    triangle_cross(&a, &b, &c)
}

/// Area of every face, `(n_faces)`.
pub fn face_areas(mesh: &Mesh) -> Vec<f64> {
    (0..mesh.n_faces()).map(|f| 0.5 * face_cross(mesh, f).norm()).collect()
}

/// Unit normal of every face (zero for a zero-area face), `(n_faces)`.
pub fn face_normals(mesh: &Mesh) -> Vec<Vec3> {
    (0..mesh.n_faces())
        .map(|f| {
            let c = face_cross(mesh, f);
            let l = c.norm();
            if l > 0.0 {
                c / l
            } else {
                Vec3::zeros()
            }
        })
        .collect()
}

/// Total surface area Σ_f ½‖(v1 − v0) × (v2 − v0)‖.
pub fn total_area(mesh: &Mesh) -> f64 {
    surface_area(mesh.vertices(), mesh.faces())
}

/// [`total_area`] of `faces` over `vertices` (for triangle soups that are not a [`Mesh`] yet).
pub fn surface_area(vertices: &[Vec3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|t| {
            0.5 * triangle_cross(&vertices[t[0] as usize], &vertices[t[1] as usize], &vertices[t[2] as usize]).norm()
        })
        .sum()
}

/// Signed volume enclosed by the faces over `vertices` (divergence theorem: Σ tetrahedra to the
/// vertex mean, as the official `compute_volume_shifted`); positive for outward-oriented closed meshes.
pub fn signed_volume(vertices: &[Vec3], faces: &[[u32; 3]]) -> f64 {
    if vertices.is_empty() {
        return 0.0;
    }
    let m = vertices.iter().fold(Vec3::zeros(), |s, v| s + v) / vertices.len() as f64;
    faces
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|k| vertices[k as usize] - m);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0
}

/// Plain vertex mean (not area-weighted), as the official preprocessing centres by it.
pub fn centroid(mesh: &Mesh) -> Vec3 {
    let n = mesh.n_vertices().max(1) as f64;
    mesh.vertices().iter().fold(Vec3::zeros(), |s, v| s + v) / n
}

/// Axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Aabb {
    /// Length of the diagonal.
    pub fn diagonal(&self) -> f64 {
        (self.max - self.min).norm()
    }
}

/// Bounding box of the vertices (`None` for a mesh without vertices).
pub fn bounding_box(mesh: &Mesh) -> Option<Aabb> {
    let first = *mesh.vertices().first()?;
    Some(
        mesh.vertices()
            .iter()
            .fold(Aabb { min: first, max: first }, |b, v| Aabb { min: b.min.inf(v), max: b.max.sup(v) }),
    )
}

/// Faces whose area is at most `rel_eps` × (bounding-box diagonal)², i.e. geometrically degenerate
/// (includes faces with a repeated index).
pub fn zero_area_faces(mesh: &Mesh, rel_eps: f64) -> Vec<usize> {
    let d = bounding_box(mesh).map_or(0.0, |b| b.diagonal());
    let tol = rel_eps * d * d;
    (0..mesh.n_faces()).filter(|&f| 0.5 * face_cross(mesh, f).norm() <= tol).collect()
}
