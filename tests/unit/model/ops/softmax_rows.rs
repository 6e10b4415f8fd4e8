//! Unit tests of `src/model/ops/softmax_rows.rs`.

use candle_core::{DType, Device, Tensor};

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).unwrap().abs().unwrap().max_all().unwrap().to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn f32_rows_agree_with_candle_and_sum_to_one() {
    let dev = Device::Cpu;
    let s = Tensor::randn(0f32, 1.0, (40, 2000), &dev).unwrap();
    let ours = neuromorph::model::ops::softmax_rows::softmax_rows(&s, 100.0).unwrap();
    let theirs = candle_nn::ops::softmax(&(&s * 100.0).unwrap(), 1).unwrap();
    // Relative to the row maximum (≥ 1/2000): the fast exp is within 2 ulp.
    assert!(max_abs(&ours, &theirs) < 1e-6, "{}", max_abs(&ours, &theirs));
    let sums = ours.sum(1).unwrap().to_vec1::<f32>().unwrap();
    assert!(sums.iter().all(|s| (s - 1.0).abs() < 1e-5), "{sums:?}");
}

#[test]
fn a_scale_that_is_not_positive_is_an_error() {
    let a = Tensor::zeros((3, 4), DType::F32, &Device::Cpu).unwrap();
    assert!(neuromorph::model::ops::softmax_rows::softmax_rows(&a, 0.0).is_err());
}
