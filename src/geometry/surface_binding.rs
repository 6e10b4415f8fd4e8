//! Points bound to the surface of a triangle mesh, so that a deformation of the mesh carries
//! them along: how the augment stage lifts the network's sub-mesh poses to every vertex of the
//! full-resolution mesh (docs/augment.md, "Full resolution").
//!
//! Each point p is bound to its closest point q on the mesh (exact: a k-d tree of face centroids
//! with a radius bound, then the closest point of every candidate triangle): the face, the
//! barycentric coordinates of q, and the offset p − q in the face's orthonormal frame
//! (e₁ along the first edge, n the unit normal, e₂ = n × e₁). A deformed mesh moves q with the
//! barycentric coordinates and the offset with the deformed face's frame:
//! p' = Σ βₖ vₖ' + o₁e₁' + o₂e₂' + o₃n'. So
//! - the undeformed mesh gives every point back (up to rounding),
//! - a rigid motion of the mesh moves every point rigidly (frames rotate with their faces),
//! - the offsets are the fine mesh's detail (mostly along the normal), kept at their size
//!   rather than flattened onto the coarse surface, and turned with the local surface.
//!
//! A displacement-field interpolation (each point moved by the barycentric mean of its face's
//! vertex displacements) is smoother across faces but turns no offsets: a rotation by R moves a
//! point off the surface by (R − I)·offset. Offsets here are a fraction of the coarse edge length,
//! so the frame's jump between neighbouring faces is that small too.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::math::Vec3;
use crate::mesh::Mesh;

/// Why points could not be bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BindError {
    /// The mesh has no face of positive area.
    #[error("the mesh has no triangle of positive area to bind to")]
    NoFaces,
}

/// One point's binding.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// The face the point is bound to.
    pub face: u32,
    bary: [f64; 3],
    offset: [f64; 3],
}

/// Points bound to a mesh's triangles ([`bind_to_surface`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceBinding {
    faces: Vec<[u32; 3]>,
    n_mesh_vertices: usize,
    /// One binding per point, in the points' order.
    pub bound: Vec<Bound>,
}

/// The closest point of triangle (a, b, c) to p and its barycentric coordinates (Ericson,
/// *Real-Time Collision Detection*, §5.1.5: Voronoi regions of vertices, edges, face).
pub fn closest_point_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, [f64; 3]) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, [1.0 - v, v, 0.0]);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (a + ab * v + ac * w, [1.0 - v - w, v, w])
}

/// The orthonormal frame (e₁, e₂, n) of triangle (a, b, c); `None` when it is degenerate.
fn frame(a: Vec3, b: Vec3, c: Vec3) -> Option<[Vec3; 3]> {
    let e1 = b - a;
    let n = e1.cross(&(c - a));
    let (l1, ln) = (e1.norm(), n.norm());
    // Relative test: a sliver whose normal is lost in rounding has no usable frame.
    if !(l1 > 0.0 && ln > 1e-12 * l1 * l1) {
        return None;
    }
    let (e1, n) = (e1 / l1, n / ln);
    Some([e1, n.cross(&e1), n])
}

/// The three corner positions of face `f`.
pub fn corners(vertices: &[Vec3], f: [u32; 3]) -> [Vec3; 3] {
    f.map(|k| vertices[k as usize])
}

/// Binds every point of `points` to the closest point of `mesh`'s surface (faces without a frame,
/// i.e. of zero area, are never chosen). Exact closest points; ties go to the lower face index.
pub fn bind_to_surface(points: &[Vec3], mesh: &Mesh) -> Result<SurfaceBinding, BindError> {
    let v = mesh.vertices();
    let usable: Vec<u32> =
        (0..mesh.n_faces() as u32).filter(|&f| frame_of(v, mesh.faces()[f as usize]).is_some()).collect();
    if usable.is_empty() {
        return Err(BindError::NoFaces);
    }
    let centroids: Vec<[f64; 3]> = usable
        .iter()
        .map(|&f| {
            let [a, b, c] = corners(v, mesh.faces()[f as usize]);
            let m = (a + b + c) / 3.0;
            [m.x, m.y, m.z]
        })
        .collect();
    // Any face within distance d of p has its centroid within d + r_max of p.
    let r_max = usable
        .iter()
        .zip(&centroids)
        .map(|(&f, m)| {
            let m = Vec3::new(m[0], m[1], m[2]);
            corners(v, mesh.faces()[f as usize]).iter().map(|c| (c - m).norm()).fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&centroids);
    let bound = points
        .par_iter()
        .map(|&p| {
            let q = [p.x, p.y, p.z];
            let first = tree.nearest_one::<SquaredEuclidean>(&q).item as usize;
            let closest = |f: u32| {
                let [a, b, c] = corners(v, mesh.faces()[f as usize]);
                let (x, bary) = closest_point_on_triangle(p, a, b, c);
                ((p - x).norm_squared(), f, x, bary)
            };
            let mut best = closest(usable[first]);
            let reach = best.0.sqrt() + r_max;
            for nb in tree.within_unsorted::<SquaredEuclidean>(&q, reach * reach * (1.0 + 1e-12)) {
                let cand = closest(usable[nb.item as usize]);
                if cand.0 < best.0 || (cand.0 == best.0 && cand.1 < best.1) {
                    best = cand;
                }
            }
            let (_, face, x, bary) = best;
            let [e1, e2, n] = frame_of(v, mesh.faces()[face as usize]).expect("usable faces have a frame");
            let o = p - x;
            Bound { face, bary, offset: [o.dot(&e1), o.dot(&e2), o.dot(&n)] }
        })
        .collect();
    Ok(SurfaceBinding { faces: mesh.faces().to_vec(), n_mesh_vertices: mesh.n_vertices(), bound })
}

fn frame_of(v: &[Vec3], f: [u32; 3]) -> Option<[Vec3; 3]> {
    let [a, b, c] = corners(v, f);
    frame(a, b, c)
}

impl SurfaceBinding {
    /// Number of bound points.
    pub fn len(&self) -> usize {
        self.bound.len()
    }

    /// True when no point is bound.
    pub fn is_empty(&self) -> bool {
        self.bound.is_empty()
    }

    /// Vertex count of the mesh the points are bound to (what [`Self::apply`] expects).
    pub fn n_mesh_vertices(&self) -> usize {
        self.n_mesh_vertices
    }

    /// The bound points carried by the mesh deformed to `deformed` (its vertex positions, in the
    /// bound mesh's vertex order). A face that degenerates in `deformed` moves its points with
    /// their barycentric coordinates only.
    ///
    /// # Panics
    /// When `deformed.len()` differs from [`Self::n_mesh_vertices`].
    pub fn apply(&self, deformed: &[Vec3]) -> Vec<Vec3> {
        assert_eq!(deformed.len(), self.n_mesh_vertices, "deformed mesh has the wrong vertex count");
        self.bound
            .par_iter()
            .map(|b| {
                let f = self.faces[b.face as usize];
                let [p0, p1, p2] = corners(deformed, f);
                let q = p0 * b.bary[0] + p1 * b.bary[1] + p2 * b.bary[2];
                match frame(p0, p1, p2) {
                    Some([e1, e2, n]) => q + e1 * b.offset[0] + e2 * b.offset[1] + n * b.offset[2],
                    None => q,
                }
            })
            .collect()
    }
}
