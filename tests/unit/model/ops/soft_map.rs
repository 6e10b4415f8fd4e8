//! Unit tests of `src/model/ops/soft_map.rs`.

use candle_core::{DType, Device, Tensor};

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).unwrap().abs().unwrap().max_all().unwrap().to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn soft_map_equals_softmax_of_the_product_both_ways_with_gradients() {
    let dev = Device::Cpu;
    // 37 columns: two full lanes of 16 and a tail.
    let a = candle_core::Var::randn(0f64, 1.0, (23, 5), &dev).unwrap();
    let b = candle_core::Var::randn(0f64, 1.0, (37, 5), &dev).unwrap();
    let w = Tensor::randn(0f64, 1.0, (23, 37), &dev).unwrap();
    let wt = Tensor::randn(0f64, 1.0, (37, 23), &dev).unwrap();
    let run = |fused: bool| {
        let (p, q) = if fused {
            (
                neuromorph::model::ops::soft_map::soft_map(&a, &b, 3.0).unwrap(),
                neuromorph::model::ops::soft_map::soft_map(&b, &a, 3.0).unwrap(),
            )
        } else {
            let s = (a.matmul(&b.t().unwrap()).unwrap() * 3.0).unwrap();
            (
                candle_nn::ops::softmax(&s, 1).unwrap(),
                candle_nn::ops::softmax(&s.t().unwrap().contiguous().unwrap(), 1).unwrap(),
            )
        };
        let loss = ((&p * &w).unwrap().sum_all().unwrap() + (&q * &wt).unwrap().sum_all().unwrap()).unwrap();
        let g = loss.backward().unwrap();
        (p, q, g.get(&a).unwrap().clone(), g.get(&b).unwrap().clone())
    };
    let (got, want) = (run(true), run(false));
    for (x, y, what) in
        [(&got.0, &want.0, "Π"), (&got.1, &want.1, "Π_inv"), (&got.2, &want.2, "∂a"), (&got.3, &want.3, "∂b")]
    {
        assert!(max_abs(x, y) < 1e-13, "{what} differs by {}", max_abs(x, y));
    }
}

#[test]
fn bad_arguments_are_errors() {
    let dev = Device::Cpu;
    let a = Tensor::zeros((3, 4), DType::F32, &dev).unwrap();
    let b = Tensor::zeros((5, 3), DType::F32, &dev).unwrap();
    assert!(neuromorph::model::ops::soft_map::soft_map(&a, &b, 1.0).unwrap_err().to_string().contains("soft-map"));
    assert!(neuromorph::model::ops::soft_map::soft_map(&a, &a, -1.0).is_err());
}
