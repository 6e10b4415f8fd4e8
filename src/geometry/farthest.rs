//! Farthest-point sampling of mesh vertices: a well-spread subset, deterministic (it starts at
//! vertex 0, ties go to the smallest index). Euclidean in 3-D: O(n · count).

use crate::mesh::Mesh;

/// `count` vertex indices (all of them when `count ≥ n`), each the vertex farthest from those
/// chosen before it; the first is vertex 0.
pub fn farthest_vertices(mesh: &Mesh, count: usize) -> Vec<u32> {
    let v = mesh.vertices();
    let n = v.len();
    if count >= n {
        return (0..n as u32).collect();
    }
    let mut chosen = Vec::with_capacity(count);
    let mut dist = vec![f64::INFINITY; n];
    let mut next = 0usize;
    for _ in 0..count {
        chosen.push(next as u32);
        let p = v[next];
        let mut far = (f64::NEG_INFINITY, 0usize);
        for (i, q) in v.iter().enumerate() {
            let d = (*q - p).norm_squared();
            if d < dist[i] {
                dist[i] = d;
            }
            if dist[i] > far.0 {
                far = (dist[i], i);
            }
        }
        next = far.1;
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    #[test]
    fn spreads_over_a_line_and_is_deterministic() {
        let v: Vec<Vec3> = (0..11).map(|i| Vec3::new(i as f64, 0.0, 0.0)).collect();
        let f = vec![[0u32, 1, 2]];
        let m = Mesh::new(v, f).unwrap();
        assert_eq!(farthest_vertices(&m, 3), vec![0, 10, 5]);
        assert_eq!(farthest_vertices(&m, 20).len(), 11);
    }
}
