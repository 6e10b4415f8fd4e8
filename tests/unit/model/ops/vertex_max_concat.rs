//! Unit tests of `src/model/ops/vertex_max_concat.rs`.

use candle_core::{DType, Device, Tensor, Var};

/// Equal to candle's max_keepdim + cat, forward and both gradients (f64, rows of distinct
/// values: where candle and this op agree on the max's gradient), over several work items.
#[test]
fn equals_candle_ops_with_gradients() {
    let dev = Device::Cpu;
    let h = Var::from_tensor(&Tensor::randn(0f64, 1.0, (150, 9), &dev).unwrap()).unwrap();
    let p = Var::from_tensor(&Tensor::randn(0f64, 1.0, (150, 4), &dev).unwrap()).unwrap();
    let w = Tensor::randn(0f64, 1.0, (150, 14), &dev).unwrap();
    let ours = neuromorph::model::ops::vertex_max_concat::vertex_max_concat(h.as_tensor(), p.as_tensor()).unwrap();
    let m = h.as_tensor().max_keepdim(1).unwrap();
    let theirs = Tensor::cat(&[h.as_tensor(), &m, p.as_tensor()], 1).unwrap();
    let diff = |a: &Tensor, b: &Tensor| (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap();
    assert_eq!(diff(&ours, &theirs), 0.0);
    let g1 = (ours * &w).unwrap().sum_all().unwrap().backward().unwrap();
    let g2 = (theirs * &w).unwrap().sum_all().unwrap().backward().unwrap();
    for v in [&h, &p] {
        let e = diff(g1.get(v).unwrap(), g2.get(v).unwrap());
        assert!(e < 1e-14, "gradient differs by {e}");
    }
}

#[test]
fn ties_send_the_pooled_gradient_to_the_first_maximal_channel() {
    let dev = Device::Cpu;
    let h = Var::from_tensor(&Tensor::new(&[[1f32, 3.0, 3.0, 0.0]], &dev).unwrap()).unwrap();
    let p = Var::from_tensor(&Tensor::zeros((1, 2), DType::F32, &dev).unwrap()).unwrap();
    let x = neuromorph::model::ops::vertex_max_concat::vertex_max_concat(h.as_tensor(), p.as_tensor()).unwrap();
    assert_eq!(x.to_vec2::<f32>().unwrap(), vec![vec![1.0, 3.0, 3.0, 0.0, 3.0, 0.0, 0.0]]);
    let w = Tensor::new(&[[1f32, 2.0, 3.0, 4.0, 10.0, 5.0, 6.0]], &dev).unwrap();
    let g = (x * w).unwrap().sum_all().unwrap().backward().unwrap();
    assert_eq!(g.get(&h).unwrap().to_vec2::<f32>().unwrap(), vec![vec![1.0, 12.0, 3.0, 4.0]]);
    assert_eq!(g.get(&p).unwrap().to_vec2::<f32>().unwrap(), vec![vec![5.0, 6.0]]);
}

#[test]
fn rejects_mismatched_rows() {
    let dev = Device::Cpu;
    let h = Tensor::zeros((3, 4), DType::F32, &dev).unwrap();
    let p = Tensor::zeros((2, 2), DType::F32, &dev).unwrap();
    assert!(neuromorph::model::ops::vertex_max_concat::vertex_max_concat(&h, &p).is_err());
}
