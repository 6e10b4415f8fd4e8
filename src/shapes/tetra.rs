//! Marching tetrahedra on a regular grid. Every cube is split into the six tetrahedra of the
//! Kuhn (Freudenthal) subdivision along its main diagonal; the split is the same in every cube, so
//! neighbouring cubes share face diagonals and the output is watertight and edge-manifold. Surface
//! vertices sit on grid edges and are shared through a map keyed by the edge's two grid nodes.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::geometry::measures::triangle_cross;
use crate::math::Vec3;

/// A triangle soup with shared vertices: positions and counter-clockwise faces (normals point
/// toward positive values, i.e. outward for a negative-inside function).
pub struct Polygonized {
    pub vertices: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
}

/// Polygonises the zero level set of `f` inside `[lo, hi]` with cube edge `step` (metres). The box
/// must enclose the negative region with a margin, so the surface is closed.
pub fn polygonize<F>(f: F, lo: Vec3, hi: Vec3, step: f64) -> Polygonized
where
    F: Fn(&Vec3) -> f64 + Sync,
{
    let dims: [usize; 3] = std::array::from_fn(|k| (((hi[k] - lo[k]) / step).ceil() as usize).max(1) + 1);
    let [nx, ny, nz] = dims;
    let node = |i: usize, j: usize, k: usize| (k * ny + j) * nx + i;
    let pos = |i: usize, j: usize, k: usize| lo + Vec3::new(i as f64, j as f64, k as f64) * step;
    // An exact zero at a node would put a surface vertex on it and make several crossing edges meet
    // there (degenerate triangles); a tiny positive nudge keeps every crossing strictly inside its edge.
    let nudge = step * 1e-9;
    let values: Vec<f64> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|n| {
            let (i, j, k) = (n % nx, (n / nx) % ny, n / (nx * ny));
            let v = f(&pos(i, j, k));
            if v.abs() < nudge {
                nudge
            } else {
                v
            }
        })
        .collect();

    // The six Kuhn tetrahedra: walk from corner 000 to 111 adding one axis at a time.
    const PERMS: [[usize; 3]; 6] = [[0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]];
    let tets: Vec<[[usize; 3]; 4]> = PERMS
        .iter()
        .map(|p| {
            let mut c = [0usize; 3];
            let mut out = [[0usize; 3]; 4];
            for (s, slot) in out.iter_mut().enumerate() {
                if s > 0 {
                    c[p[s - 1]] = 1;
                }
                *slot = c;
            }
            out
        })
        .collect();

    let mut edge_vertex: HashMap<(usize, usize), u32> = HashMap::new();
    let mut vertices: Vec<Vec3> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    for k in 0..nz - 1 {
        for j in 0..ny - 1 {
            for i in 0..nx - 1 {
                for tet in &tets {
                    let ids: [(usize, usize, usize); 4] =
                        std::array::from_fn(|c| (i + tet[c][0], j + tet[c][1], k + tet[c][2]));
                    let n: [usize; 4] = std::array::from_fn(|c| node(ids[c].0, ids[c].1, ids[c].2));
                    let v: [f64; 4] = std::array::from_fn(|c| values[n[c]]);
                    let inside: Vec<usize> = (0..4).filter(|&c| v[c] < 0.0).collect();
                    if inside.is_empty() || inside.len() == 4 {
                        continue;
                    }
                    let outside: Vec<usize> = (0..4).filter(|&c| v[c] >= 0.0).collect();
                    let p: [Vec3; 4] = std::array::from_fn(|c| pos(ids[c].0, ids[c].1, ids[c].2));
                    let mut crossing = |a: usize, b: usize| -> (u32, Vec3) {
                        let key = (n[a].min(n[b]), n[a].max(n[b]));
                        let mid = (p[a] + p[b]) * 0.5;
                        let id = *edge_vertex.entry(key).or_insert_with(|| {
                            let t = v[a] / (v[a] - v[b]);
                            vertices.push(p[a] + (p[b] - p[a]) * t);
                            (vertices.len() - 1) as u32
                        });
                        (id, mid)
                    };
                    let polygon: Vec<(u32, Vec3)> = match (inside.len(), outside.len()) {
                        (1, 3) => outside.iter().map(|&o| crossing(inside[0], o)).collect(),
                        (3, 1) => inside.iter().map(|&c| crossing(c, outside[0])).collect(),
                        _ => {
                            let (a, b, c, d) = (inside[0], inside[1], outside[0], outside[1]);
                            vec![crossing(a, c), crossing(a, d), crossing(b, d), crossing(b, c)]
                        }
                    };
                    // Orientation from the edge midpoints: with crossings strictly inside their
                    // edges the triangles' orientation equals that of the midpoint polygon, which is
                    // well shaped, so the sign test is robust even for sliver output triangles.
                    let cin = inside.iter().map(|&c| p[c]).sum::<Vec3>() / inside.len() as f64;
                    let cout = outside.iter().map(|&c| p[c]).sum::<Vec3>() / outside.len() as f64;
                    let dir = cout - cin;
                    for t in 1..polygon.len() - 1 {
                        let (a, b, c) = (polygon[0], polygon[t], polygon[t + 1]);
                        let nrm = triangle_cross(&a.1, &b.1, &c.1);
                        if nrm.dot(&dir) >= 0.0 {
                            faces.push([a.0, b.0, c.0]);
                        } else {
                            faces.push([a.0, c.0, b.0]);
                        }
                    }
                }
            }
        }
    }
    Polygonized { vertices, faces }
}
