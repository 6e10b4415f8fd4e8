//! Unit tests of `src/geometry/decimate/rule.rs`.

use neuromorph::geometry::decimate::rule::*;

#[test]
fn edge_noise_is_symmetric_salted_and_unit_variance() {
    assert_eq!(edge_noise(1, 3, 9), edge_noise(1, 9, 3));
    assert_ne!(edge_noise(1, 3, 9), edge_noise(2, 3, 9));
    let z: Vec<f64> = (0..20000u32).map(|i| edge_noise(42, i, i + 1)).collect();
    let mean = z.iter().sum::<f64>() / z.len() as f64;
    let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / z.len() as f64;
    assert!(mean.abs() < 0.03, "mean {mean}");
    assert!((var - 1.0).abs() < 0.03, "variance {var}");
    assert!(z.iter().all(|x| x.abs() <= 3f64.sqrt()));
}
