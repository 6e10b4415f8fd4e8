//! Unit tests of `src/model/kernels/fast_exp.rs`.

use neuromorph::model::kernels::fast_exp::exp_f32;

fn ulps(a: f32, b: f32) -> i64 {
    (a.to_bits() as i64 - b.to_bits() as i64).abs()
}

#[test]
fn within_two_ulp_of_libm_over_the_whole_range() {
    let (lo, hi) = (-87.336_55f32, 88.722_83f32);
    let steps = 2_000_000;
    let mut worst = (0, 0.0f32);
    for i in 0..=steps {
        let x = lo + (hi - lo) * i as f32 / steps as f32;
        let (got, want) = (exp_f32(x), (x as f64).exp() as f32);
        let u = ulps(got, want);
        if u > worst.0 {
            worst = (u, x);
        }
    }
    assert!(worst.0 <= 2, "{} ulp at x = {}", worst.0, worst.1);
}

#[test]
fn exact_points_and_the_edges_of_the_range() {
    assert_eq!(exp_f32(0.0), 1.0);
    assert_eq!(exp_f32(-0.0), 1.0);
    assert_eq!(exp_f32(-100.0), 0.0);
    assert_eq!(exp_f32(f32::NEG_INFINITY), 0.0);
    assert_eq!(exp_f32(89.0), f32::INFINITY);
    assert!(exp_f32(f32::NAN).is_nan());
    // Just inside both ends: normal and finite.
    assert!(exp_f32(-87.33).is_normal());
    assert!(exp_f32(88.72).is_finite());
    for x in [1.0f32, -1.0, 10.0, -10.0, 0.5, -0.346_573_6] {
        assert!(ulps(exp_f32(x), (x as f64).exp() as f32) <= 1, "x = {x}");
    }
}
