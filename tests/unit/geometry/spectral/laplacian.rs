//! Unit tests of `src/geometry/spectral/laplacian.rs`.

use neuromorph::geometry::spectral::laplacian::*;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;

/// An (m+1)×(m+1) vertex grid on [0,1]² (z = 0), split along alternating diagonals.
pub(crate) fn grid(m: usize) -> Mesh {
    let mut v = Vec::new();
    for j in 0..=m {
        for i in 0..=m {
            v.push(Vec3::new(i as f64 / m as f64, j as f64 / m as f64, 0.0));
        }
    }
    let id = |i: usize, j: usize| (j * (m + 1) + i) as u32;
    let mut f = Vec::new();
    for j in 0..m {
        for i in 0..m {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            if (i + j) % 2 == 0 {
                f.push([a, b, c]);
                f.push([a, c, d]);
            } else {
                f.push([a, b, d]);
                f.push([b, c, d]);
            }
        }
    }
    Mesh::new(v, f).unwrap()
}

#[test]
fn flat_grid_kills_linear_functions_inside() {
    let m = 8;
    // Shear the grid so the triangles are not right-angled (cotangents ≠ 0, 1).
    let g = grid(m);
    let sheared: Vec<Vec3> = g
        .vertices()
        .iter()
        .map(|p| Vec3::new(p.x + 0.3 * p.y + 0.05 * (p.x * 7.0).sin() * p.y * (1.0 - p.y), p.y, 0.0))
        .collect();
    let g = g.with_vertices(sheared).unwrap();
    let op = cotangent_laplacian(&g);
    for lin in [|p: &Vec3| p.x, |p: &Vec3| p.y, |p: &Vec3| 2.0 * p.x - 3.0 * p.y + 1.0] {
        let x: Vec<f64> = g.vertices().iter().map(lin).collect();
        let mut y = vec![0.0; x.len()];
        op.stiffness.mul_vec(&x, &mut y);
        for j in 1..m {
            for i in 1..m {
                let k = j * (m + 1) + i;
                assert!(y[k].abs() < 1e-12, "vertex {k}: L x = {}", y[k]);
            }
        }
    }
    let ones = vec![1.0; g.n_vertices()];
    let mut y = vec![0.0; ones.len()];
    op.stiffness.mul_vec(&ones, &mut y);
    assert!(y.iter().all(|v| v.abs() < 1e-12));
    let area = neuromorph::geometry::total_area(&g);
    assert!((op.mass.iter().sum::<f64>() - area).abs() < 1e-12 * area);
    assert_eq!(op.degenerate_faces, 0);
    // Symmetric, non-positive off the diagonal on this (acute-ish) grid is not required;
    // symmetry is.
    for i in 0..op.stiffness.n() {
        let (c, v) = op.stiffness.row(i);
        for (&j, &a) in c.iter().zip(v) {
            assert_eq!(a, op.stiffness.get(j, i));
        }
    }
}

#[test]
fn degenerate_faces_contribute_nothing() {
    let v = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.0, 0.0], [5.0, 5.0, 5.0]];
    // A good face, a repeated index, three collinear corners; vertex 4 is on no face.
    let f = [[0, 1, 2], [0, 0, 1], [0, 1, 3]];
    let op = cotangent_laplacian(&Mesh::from_arrays(&v, &f).unwrap());
    assert_eq!(op.degenerate_faces, 2);
    assert!(op.stiffness.values().iter().all(|x| x.is_finite()));
    assert!((op.mass.iter().sum::<f64>() - 0.5).abs() < 1e-15);
    assert_eq!((op.mass[3], op.mass[4]), (0.0, 0.0));
    // Right angle at 0: edge 1–2 has cot 0; edges 0–1 and 0–2 have cot 45° = 1.
    assert!((op.stiffness.get(0, 1) + 0.5).abs() < 1e-15 && op.stiffness.get(1, 2).abs() < 1e-15);
}
