//! Test meshes with known geodesics for the geodesic tests: planar grids (the icosphere is in
//! `tests/common`).
#![allow(dead_code)]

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
