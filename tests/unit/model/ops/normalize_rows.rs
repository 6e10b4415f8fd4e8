//! Unit tests of `src/model/ops/normalize_rows.rs`.

use candle_core::{Device, Tensor, Var};

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn normalize_rows_and_its_gradient_equal_the_candle_ops() {
    let dev = Device::Cpu;
    let f = Var::from_tensor(&Tensor::randn(0f64, 1.0, (37, 19), &dev).unwrap()).unwrap();
    let w = Tensor::randn(0f64, 1.0, (37, 19), &dev).unwrap();
    let (fast, slow) = (
        neuromorph::model::ops::normalize_rows::normalize_rows(&f).unwrap(),
        neuromorph::model::ops::normalize_rows::normalize_rows_reference(&f).unwrap(),
    );
    assert!(max_abs(&fast, &slow) < 1e-15);
    let gf = (&fast * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let gs = (&slow * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let d = max_abs(gf.get(&f).unwrap(), gs.get(&f).unwrap());
    assert!(d < 1e-14, "gradient differs by {d}");
}

#[test]
fn a_zero_row_gives_nan_as_the_official_code() {
    let f = Tensor::new(&[[0f32, 0.0], [3.0, 4.0]], &Device::Cpu).unwrap();
    let y = neuromorph::model::ops::normalize_rows::normalize_rows(&f).unwrap().to_vec2::<f32>().unwrap();
    assert!(y[0].iter().all(|v| v.is_nan()));
    assert_eq!(y[1], vec![0.6, 0.8]);
}
