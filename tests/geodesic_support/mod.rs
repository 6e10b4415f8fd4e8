//! Test meshes with known geodesics for the geodesic tests: planar grids and an icosphere.
#![allow(dead_code)]

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

/// A planar `(nx+1) × (ny+1)` grid on `[0, sx] × [0, sy]`, every cell split along the same
/// diagonal (so edge paths are octile in two quadrants and Manhattan in the other two).
pub fn plane_grid(nx: usize, ny: usize, sx: f64, sy: f64) -> Mesh {
    let mut v = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            v.push(Vec3::new(sx * i as f64 / nx as f64, sy * j as f64 / ny as f64, 0.0));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(v, f).unwrap()
}

/// A planar triangular lattice squashed in y so every triangle has a 127° obtuse angle:
/// rows of points (i + j/2, h·j), h = 0.25.
pub fn obtuse_plane(nx: usize, ny: usize) -> Mesh {
    let h = 0.25;
    let mut v = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            v.push(Vec3::new(i as f64 + 0.5 * j as f64, h * j as f64, 0.0));
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            f.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
            f.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(v, f).unwrap()
}

/// Icosphere of radius 1 after `levels` midpoint subdivisions (10·4^levels + 2 vertices).
pub fn icosphere(levels: usize) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        [-1., t, 0.],
        [1., t, 0.],
        [-1., -t, 0.],
        [1., -t, 0.],
        [0., -1., t],
        [0., 1., t],
        [0., -1., -t],
        [0., 1., -t],
        [t, 0., -1.],
        [t, 0., 1.],
        [-t, 0., -1.],
        [-t, 0., 1.],
    ]
    .iter()
    .map(|p| Vec3::new(p[0], p[1], p[2]).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut nf = Vec::with_capacity(f.len() * 4);
        for t in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                m[k] = *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                });
            }
            nf.push([t[0], m[0], m[2]]);
            nf.push([t[1], m[1], m[0]]);
            nf.push([t[2], m[2], m[1]]);
            nf.push([m[0], m[1], m[2]]);
        }
        f = nf;
    }
    Mesh::new(v, f).unwrap()
}

/// Great-circle distance on the unit sphere between the directions of `a` and `b`.
pub fn great_circle(a: &Vec3, b: &Vec3) -> f64 {
    let (a, b) = (a.normalize(), b.normalize());
    a.cross(&b).norm().atan2(a.dot(&b))
}

/// Writes an OFF file (for the Python oracles).
pub fn write_off(path: &Path, mesh: &Mesh) {
    let mut s = format!("OFF\n{} {} 0\n", mesh.n_vertices(), mesh.n_faces());
    for p in mesh.vertices() {
        s.push_str(&format!("{:.17e} {:.17e} {:.17e}\n", p.x, p.y, p.z));
    }
    for t in mesh.faces() {
        s.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    std::fs::File::create(path).unwrap().write_all(s.as_bytes()).unwrap();
}

/// Mean relative error of `got` against `exact` over entries with `exact ≥ frac · max(exact)`
/// (pairs near the source are excluded: there a relative error is dominated by the first ring).
pub fn mean_rel_error(got: &[f64], exact: &[f64], frac: f64) -> f64 {
    let max = exact.iter().copied().filter(|d| d.is_finite()).fold(0.0, f64::max);
    let (mut s, mut k) = (0.0, 0usize);
    for (g, e) in got.iter().zip(exact) {
        if e.is_finite() && *e >= frac * max && *e > 0.0 {
            s += (g - e).abs() / e;
            k += 1;
        }
    }
    s / k.max(1) as f64
}
