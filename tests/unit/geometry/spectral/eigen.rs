//! Unit tests of `src/geometry/spectral/eigen.rs`.

use neuromorph::geometry::spectral::eigen::*;
use neuromorph::geometry::spectral::SpectralError;
use neuromorph::math::Vec3;
use neuromorph::mesh::Mesh;
use std::collections::HashMap;

/// Unit icosphere after `levels` midpoint subdivisions.
fn icosphere(levels: usize) -> Mesh {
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
        let mut nf = Vec::new();
        for tri in &f {
            let mut m = [0u32; 3];
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                m[k] = *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                });
            }
            nf.extend([[tri[0], m[0], m[2]], [tri[1], m[1], m[0]], [tri[2], m[2], m[1]], [m[0], m[1], m[2]]]);
        }
        f = nf;
    }
    Mesh::new(v, f).unwrap()
}

#[test]
fn sphere_spectrum_is_l_l_plus_1_with_multiplicities() {
    let r = 2.0;
    let s = icosphere(4);
    let s = s.with_vertices(s.vertices().iter().map(|p| p * r).collect()).unwrap();
    let e = laplace_eigen(&s, &EigenOptions::with_k(36)).unwrap();
    assert!(e.values[0].abs() < 1e-9, "λ0 = {}", e.values[0]);
    let mut j = 0;
    for l in 0..6usize {
        let want = (l * (l + 1)) as f64 / (r * r);
        for _ in 0..(2 * l + 1) {
            let got = e.values[j];
            assert!((got - want).abs() <= 0.02 * want + 1e-9, "λ{j} = {got}, want {want} (l = {l})");
            j += 1;
        }
    }
    assert!(e.stats.max_residual <= 1e-10, "{:?}", e.stats);
    assert!(e.stats.max_orthogonality_error < 1e-10, "{:?}", e.stats);
    assert!(e.values.windows(2).all(|w| w[0] <= w[1]));
    // Same input, same bits.
    assert_eq!(laplace_eigen(&s, &EigenOptions::with_k(36)).unwrap(), e);
}

#[test]
fn tiny_and_broken_meshes_are_errors_not_panics() {
    let tri = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.]], &[[0, 1, 2]]).unwrap();
    // Three vertices: all three pairs (the Krylov space is the whole space).
    let e = laplace_eigen(&tri, &EigenOptions::with_k(3)).unwrap();
    assert!(e.values[0].abs() < 1e-12 && e.values[2] > e.values[1]);
    assert!(matches!(laplace_eigen(&tri, &EigenOptions::with_k(4)), Err(SpectralError::TooFewVertices { .. })));
    let flat = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [2., 0., 0.]], &[[0, 1, 2]]).unwrap();
    assert!(matches!(laplace_eigen(&flat, &EigenOptions::with_k(1)), Err(SpectralError::NoArea)));
    // An unreferenced vertex is left out and gets 0.
    let extra = Mesh::from_arrays(&[[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [9., 9., 9.]], &[[0, 1, 2]]).unwrap();
    let e = laplace_eigen(&extra, &EigenOptions::with_k(2)).unwrap();
    assert_eq!((e.vector(0)[3], e.vector(1)[3], e.stats.massless_vertices), (0.0, 0.0, 1));
}
