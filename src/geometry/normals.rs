//! Vertex normals: area-weighted, angle-weighted, uniform, and the official NeuroMorph variant.

use crate::math::Vec3;
use crate::mesh::Mesh;

use super::measures::face_cross;

/// How face normals are weighted when summed at a vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalWeighting {
    /// By face area (open3d `compute_vertex_normals`, pymeshlab `By Area`).
    Area,
    /// By the interior angle at the vertex (pymeshlab `By Angle`).
    Angle,
    /// Unit face normals summed without weights (pymeshlab `Simple Average`).
    Uniform,
}

/// Unit vertex normals (zero where the weighted sum vanishes), `(n_vertices)`.
pub fn vertex_normals(mesh: &Mesh, weighting: NormalWeighting) -> Vec<Vec3> {
    let mut acc = vec![Vec3::zeros(); mesh.n_vertices()];
    for (f, tri) in mesh.faces().iter().enumerate() {
        let c = face_cross(mesh, f);
        let len = c.norm();
        if len == 0.0 {
            continue;
        }
        match weighting {
            Weighting::Area => tri.iter().for_each(|&k| acc[k as usize] += c),
            Weighting::Uniform => tri.iter().for_each(|&k| acc[k as usize] += c / len),
            Weighting::Angle => {
                let p = mesh.triangle(f);
                for k in 0..3 {
                    let e1 = p[(k + 1) % 3] - p[k];
                    let e2 = p[(k + 2) % 3] - p[k];
                    let angle = e1.angle(&e2);
                    acc[tri[k] as usize] += c / len * angle;
                }
            }
        }
    }
    acc.into_iter()
        .map(|n| {
            let l = n.norm();
            if l > 0.0 {
                n / l
            } else {
                Vec3::zeros()
            }
        })
        .collect()
}
use NormalWeighting as Weighting;

/// Vertex normals exactly as the official code computes them (spec §2.1), in f32 as it does:
/// face normal (10⁴(v1−v0)) × (10⁴(v2−v0)) summed at each vertex, divided by (10⁻⁵ + ‖n‖).
pub fn vertex_normals_neuromorph(vertices: &[[f32; 3]], faces: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![[0f32; 3]; vertices.len()];
    for t in faces {
        let v0 = vertices[t[0] as usize];
        let v1 = vertices[t[1] as usize];
        let v2 = vertices[t[2] as usize];
        let a = [1e4 * (v1[0] - v0[0]), 1e4 * (v1[1] - v0[1]), 1e4 * (v1[2] - v0[2])];
        let b = [1e4 * (v2[0] - v0[0]), 1e4 * (v2[1] - v0[1]), 1e4 * (v2[2] - v0[2])];
        let n = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
        for &k in t {
            for d in 0..3 {
                acc[k as usize][d] += n[d];
            }
        }
    }
    acc.into_iter()
        .map(|n| {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() + 1e-5;
            [n[0] / l, n[1] / l, n[2] / l]
        })
        .collect()
}
