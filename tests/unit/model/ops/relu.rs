//! Unit tests of `src/model/ops/relu.rs`.

use candle_core::{Device, Tensor};

use neuromorph::model::kernels::fill::ELEMS;

/// Sizes around the work-item length, so that the last item is partial.
const LENS: [usize; 3] = [7, ELEMS, 3 * ELEMS + 5];

#[test]
fn parallel_relu_and_its_gradient_equal_pytorchs_rule() {
    let dev = Device::Cpu;
    for len in LENS {
        let mut xs: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
        xs[len / 2] = 0.0; // PyTorch's relu passes no gradient at 0 (candle's passes 1).
        let x = candle_core::Var::from_vec(xs.clone(), len, &dev).unwrap();
        let w: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
        let y = neuromorph::model::ops::relu::relu_parallel(&x).unwrap();
        let ys: Vec<f64> = y.to_vec1().unwrap();
        let g = (y * Tensor::new(w.as_slice(), &dev).unwrap()).unwrap().sum_all().unwrap().backward().unwrap();
        let gs: Vec<f64> = g.get(&x).unwrap().to_vec1().unwrap();
        for k in 0..len {
            assert_eq!(ys[k], xs[k].max(0.0));
            assert_eq!(gs[k], if xs[k] > 0.0 { w[k] } else { 0.0 }, "at {k}, x = {}", xs[k]);
        }
    }
}

#[test]
fn detached_relu_equals_its_serial_definition() {
    let dev = Device::Cpu;
    for len in LENS {
        let x = Tensor::randn(0f64, 1.0, (len, 1), &dev).unwrap();
        let xs: Vec<f64> = x.flatten_all().unwrap().to_vec1().unwrap();
        let r: Vec<f64> =
            neuromorph::model::ops::relu::relu_detached(&x).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        assert_eq!(r, xs.iter().map(|&a| a.max(0.0)).collect::<Vec<_>>());
    }
}
