//! Unit tests of `src/train/val_error.rs`.

use nalgebra::Vector3;
use neuromorph::mesh::Mesh;
use neuromorph::train::val_error::*;

fn grid(n: usize) -> Mesh {
    let mut v = Vec::new();
    for i in 0..n {
        for j in 0..n {
            v.push(Vector3::new(i as f64, j as f64, 0.0));
        }
    }
    let mut f = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = (i * n + j) as u32;
            f.push([a, a + n as u32, a + 1]);
            f.push([a + 1, a + n as u32, a + n as u32 + 1]);
        }
    }
    Mesh::new(v, f).unwrap()
}

#[test]
fn truth_maps_samples_and_nearest() {
    let full = grid(4);
    // A "sub-mesh" of the corners: vertices 0, 3, 12, 15.
    let samples = [0u32, 3, 12, 15];
    let sub_v: Vec<_> = samples.iter().map(|&s| full.vertices()[s as usize]).collect();
    let sub = Mesh::new(sub_v, vec![[0, 2, 1], [1, 2, 3]]).unwrap();
    let t = ShapeTruth::new(&full, &samples, &sub, None).unwrap();
    assert_eq!(t.sub_to_template, vec![0, 3, 12, 15]);
    assert_eq!(t.template_to_sub[0], 0);
    assert_eq!(t.template_to_sub[1], 0); // (0,1) is nearest to (0,0)
    assert_eq!(t.template_to_sub[7], 1); // (1,3) → (0,3)
    assert_eq!(t.template_to_sub[15], 3);
    // A reversed template: point k lands on vertex 15 − k.
    let rev: Vec<u32> = (0..16).rev().collect();
    let t = ShapeTruth::new(&full, &samples, &sub, Some(&rev)).unwrap();
    assert_eq!(t.sub_to_template, vec![15, 12, 3, 0]);
    assert_eq!(t.template_to_sub[0], 3);
    assert!((t.sqrt_area - 3.0).abs() < 1e-12);
    assert!(ShapeTruth::new(&full, &[0, 99, 1, 2], &sub, None).is_err());
}
