//! Farthest-point sampling: a well-spread subset of points, deterministic (ties go to the
//! smallest index, no index is taken twice). Euclidean in 3-D: O(n · count).

use crate::math::Vec3;
use crate::mesh::Mesh;

/// `min(count, n)` indices into `points`: `first`, then each time the point farthest from those
/// chosen so far.
pub fn farthest_points(points: &[Vec3], count: usize, first: usize) -> Vec<usize> {
    let n = points.len();
    if n == 0 || count == 0 {
        return Vec::new();
    }
    let mut chosen = Vec::with_capacity(count.min(n));
    let mut nearest = vec![f64::INFINITY; n];
    let mut next = first.min(n - 1);
    while chosen.len() < count.min(n) {
        chosen.push(next);
        let q = points[next];
        nearest[next] = f64::NEG_INFINITY;
        let mut far = (f64::NEG_INFINITY, next);
        for (i, (d, p)) in nearest.iter_mut().zip(points).enumerate() {
            *d = d.min((p - q).norm_squared());
            if *d > far.0 {
                far = (*d, i);
            }
        }
        next = far.1;
    }
    chosen
}

/// `count` vertex indices of `mesh` (all of them when `count ≥ n`) by farthest-point sampling
/// from vertex 0.
pub fn farthest_vertices(mesh: &Mesh, count: usize) -> Vec<u32> {
    farthest_points(mesh.vertices(), count, 0).into_iter().map(|i| i as u32).collect()
}
