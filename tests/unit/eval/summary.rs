//! Unit tests of `src/eval/summary.rs`.

use neuromorph::eval::summary::*;

#[test]
fn quantiles_and_stats() {
    let s = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(quantile_sorted(&s, 0.5), 2.5);
    assert_eq!(quantile_sorted(&s, 0.0), 1.0);
    assert!((quantile_sorted(&s, 0.9) - 3.7).abs() < 1e-12);
    let t = [0.0, 0.5, 1.0];
    let p = PairStats::of(&[0.0, 0.0, 1.0, 0.4], 0, &t, &[0.5]);
    assert_eq!(p.curve, vec![0.5, 0.75, 1.0]);
    assert_eq!(p.under[0].fraction, 0.75);
    assert!((p.auc - 0.75).abs() < 1e-12);
    assert_eq!(p.median, 0.2);
    let q = PairStats::of(&[0.0, 0.0], 0, &t, &[0.5]);
    let mut pooled = vec![0.0, 0.0, 1.0, 0.4, 0.0, 0.0];
    let m = MethodSummary::of(&[&p, &q], &mut pooled, 1, &t, &[0.5]);
    assert!((m.mean_error - 0.35 / 2.0).abs() < 1e-12);
    assert_eq!(m.curve, vec![0.75, 0.875, 1.0]);
    assert_eq!((m.n_pairs, m.n_failed, m.n_points), (2, 1, 6));
    // A method whose every pair failed: NaN numbers survive a JSON round trip.
    let none = MethodSummary::of(&[], &mut [], 3, &t, &[0.5]);
    assert!(none.mean_error.is_nan() && none.n_failed == 3);
    let back: MethodSummary = serde_json::from_str(&serde_json::to_string(&none).unwrap()).unwrap();
    assert!(back.mean_error.is_nan() && back.pooled_quantiles[3].1.is_nan());
}
