//! Unit tests of `src/model/kernels/edgeconv_tiled.rs`.

use std::sync::Arc;

use candle_core::{Device, Tensor};

use neuromorph::model::graph::Csr;
use neuromorph::model::kernels::{gemm, segment_max};

use crate::model::graph::{kernel_test_graph, ring_test_graph};
use neuromorph::model::ops;

/// The whole-array kernels the tiles replace.
fn reference(
    x: &Tensor,
    w0b: &Tensor,
    w1: &Tensor,
    u: &Tensor,
    a: &Tensor,
    b: &Tensor,
    csr: &Arc<Csr>,
) -> (Tensor, Tensor, Vec<u32>) {
    let d = ops::gather_diff_relu(x, csr).unwrap();
    let p = gemm::matmul(&d, &w0b.t().unwrap()).unwrap();
    let hd = ops::edge_hidden(&p, u, csr, 1).unwrap();
    let q = gemm::matmul(&hd, &w1.t().unwrap()).unwrap();
    let (out, arg) = segment_max::segment_max_plus_arg(&q, b, a, csr).unwrap();
    (hd, out, arg.to_vec())
}

fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
    (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap()
}

#[test]
fn tiles_equal_the_whole_array_kernels_in_f64() {
    let dev = Device::Cpu;
    for csr in [kernel_test_graph(), ring_test_graph(300)] {
        let (n, c, h) = (csr.n, 7, 5);
        let x = Tensor::randn(0f64, 1.0, (n, c), &dev).unwrap();
        let w0b = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
        let w1 = Tensor::randn(0f64, 1.0, (h, h), &dev).unwrap();
        let [u, a, b] = [0, 1, 2].map(|_| Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap());
        let (hd, out, arg) =
            neuromorph::model::kernels::edgeconv_tiled::edge_forward(&x, &w0b, &w1, &u, &a, &b, &csr).unwrap();
        let (hd0, out0, arg0) = reference(&x, &w0b, &w1, &u, &a, &b, &csr);
        assert!(max_abs(&hd, &hd0) < 1e-12, "Hd differs by {}", max_abs(&hd, &hd0));
        assert!(max_abs(&out, &out0) < 1e-12, "out differs by {}", max_abs(&out, &out0));
        assert_eq!(*arg, arg0, "argmax differs (n = {n})");
    }
}

#[test]
fn tiled_backward_equals_the_whole_array_kernels_in_f64() {
    let dev = Device::Cpu;
    // Column blocks of the sparse products: H = 5 single columns only; 70 = 64 + 6 singles;
    // 45 = 32 + 8 + 5 singles; 16 = one 16-block.
    for (csr, h) in [
        (kernel_test_graph(), 5),
        (ring_test_graph(300), 5),
        (ring_test_graph(300), 70),
        (ring_test_graph(300), 45),
        (ring_test_graph(300), 16),
        (ring_test_graph(301), 8),
    ] {
        let (n, c) = (csr.n, 7);
        let x = Tensor::randn(0f64, 1.0, (n, c), &dev).unwrap();
        let w0b = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
        let w1 = Tensor::randn(0f64, 1.0, (h, h), &dev).unwrap();
        let [u, a, b] = [0, 1, 2].map(|_| Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap());
        let (hd, _, arg) =
            neuromorph::model::kernels::edgeconv_tiled::edge_forward(&x, &w0b, &w1, &u, &a, &b, &csr).unwrap();
        let d = ops::gather_diff_relu(&x, &csr).unwrap();
        let xr = x.relu().unwrap();
        let w0a = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
        let wab = Tensor::randn(0f64, 1.0, (2 * h, c), &dev).unwrap();
        let g = Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap();
        let gab = segment_max::segment_max_plus_arg_bwd_ab(&g, &arg, &csr).unwrap();
        let [gw1, gu, gw0b, gw0a, gwab, gx] = neuromorph::model::kernels::edgeconv_tiled::edge_backward(
            &g, &gab, &arg, &x, &xr, &hd, &w1, &w0b, &w0a, &wab, &csr,
        )
        .unwrap();
        // Reference: dense ∂Q, then candle products and the out-of-place ReLU backwards.
        let (gq, gab0) = segment_max::segment_max_plus_arg_bwd(&g, &arg, &csr).unwrap();
        assert!(max_abs(&gab, &gab0) == 0.0);
        let ghd = gq.matmul(&w1).unwrap();
        let (gpu, ep) = ops::edge_hidden_bwd(&hd, &ghd, &csr, 1).unwrap();
        let (gp, gu0) = (gpu.narrow(0, 0, ep).unwrap(), gpu.narrow(0, ep, n).unwrap());
        let gx_d = ops::gather_diff_relu_bwd(&d, &gp.matmul(&w0b).unwrap(), &csr).unwrap();
        let mask = x.gt(0.0).unwrap().to_dtype(candle_core::DType::F64).unwrap();
        let gx0 = (gx_d + (gu0.matmul(&w0a).unwrap() * mask).unwrap() + gab.matmul(&wab).unwrap()).unwrap();
        let want = [
            (gq.t().unwrap().matmul(&hd).unwrap(), gw1, "dW1"),
            (gu0.clone(), gu, "du"),
            (gp.t().unwrap().matmul(&d).unwrap(), gw0b, "dW0b"),
            (gu0.t().unwrap().matmul(&xr).unwrap(), gw0a, "dW0a"),
            (gab.t().unwrap().matmul(&x).unwrap(), gwab, "dWab"),
            (gx0, gx, "dx"),
        ];
        for (w, got, what) in &want {
            assert!(max_abs(w, got) < 1e-12, "{what} differs by {} (n = {n})", max_abs(w, got));
        }
    }
}

#[test]
fn shapes_that_do_not_fit_are_an_error() {
    let (csr, dev) = (kernel_test_graph(), Device::Cpu);
    let x = Tensor::zeros((csr.n, 4), candle_core::DType::F32, &dev).unwrap();
    let w = Tensor::zeros((3, 5), candle_core::DType::F32, &dev).unwrap();
    let w1 = Tensor::zeros((3, 3), candle_core::DType::F32, &dev).unwrap();
    let v = Tensor::zeros((csr.n, 3), candle_core::DType::F32, &dev).unwrap();
    let err = neuromorph::model::kernels::edgeconv_tiled::edge_forward(&x, &w, &w1, &v, &v, &v, &csr).unwrap_err();
    assert!(err.to_string().contains("edgeconv-tiled"), "{err}");
}
