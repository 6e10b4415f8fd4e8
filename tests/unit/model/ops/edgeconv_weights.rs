//! Unit tests of `src/model/ops/edgeconv_weights.rs`.

use candle_core::{Device, Tensor, Var};

use candle_core::DType;
use neuromorph::model::ops::edgeconv_weights::*;

/// The candle-op construction this node replaces (what `layers.rs` did before).
fn by_candle_ops(w0: &Tensor, ws: &Tensor, collapse: Option<Collapse>) -> Tensor {
    let half = w0.dim(1).unwrap() / 2;
    let f = |w: Tensor| match collapse {
        None => w,
        Some(c) => Tensor::cat(
            &[
                w.narrow(1, 0, c.h).unwrap(),
                w.narrow(1, c.h, c.h).unwrap().sum_keepdim(1).unwrap(),
                w.narrow(1, 2 * c.h, c.d).unwrap(),
            ],
            1,
        )
        .unwrap(),
    };
    let (wsa, wsb) = (f(ws.narrow(1, 0, half).unwrap()), f(ws.narrow(1, half, half).unwrap()));
    let (w0a, w0b) = (f(w0.narrow(1, 0, half).unwrap()), f(w0.narrow(1, half, half).unwrap()));
    Tensor::cat(&[(&wsa - &wsb).unwrap(), wsb, w0a, w0b], 0).unwrap()
}

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn packed_weights_and_their_gradients_equal_the_candle_construction() {
    let dev = Device::Cpu;
    for (h, half, collapse) in [(6usize, 9usize, None), (5, 2 * 5 + 3, Some(Collapse { h: 5, d: 3 }))] {
        let w0 = Var::from_tensor(&Tensor::randn(0f64, 1.0, (h, 2 * half), &dev).unwrap()).unwrap();
        let ws = Var::from_tensor(&Tensor::randn(0f64, 1.0, (h, 2 * half), &dev).unwrap()).unwrap();
        let fast = packed_edge_weights(&w0, &ws, collapse).unwrap();
        let slow = by_candle_ops(&w0, &ws, collapse);
        assert_eq!(fast.dims(), slow.dims());
        assert!(max_abs(&fast, &slow) < 1e-14, "values, collapse {collapse:?}");
        let probe = Tensor::randn(0f64, 1.0, fast.dims(), &dev).unwrap();
        let gf = (&fast * &probe).unwrap().sum_all().unwrap().backward().unwrap();
        let gs = (&slow * &probe).unwrap().sum_all().unwrap().backward().unwrap();
        for v in [&w0, &ws] {
            let d = max_abs(gf.get(v).unwrap(), gs.get(v).unwrap());
            assert!(d < 1e-13, "gradient differs by {d}, collapse {collapse:?}");
        }
    }
}

#[test]
fn a_collapse_that_does_not_fit_is_an_error() {
    let w = Tensor::zeros((4, 2 * 7), DType::F32, &Device::Cpu).unwrap();
    let err = packed_edge_weights(&w, &w, Some(Collapse { h: 4, d: 3 })).unwrap_err();
    assert!(err.to_string().contains("edgeconv-weights"), "{err}");
}
