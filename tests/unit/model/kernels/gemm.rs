//! Unit tests of `src/model/kernels/gemm.rs`.

use candle_core::{Device, Tensor};

fn close(got: &Tensor, want: &Tensor) {
    assert_eq!(got.dims(), want.dims());
    let err = (got - want).unwrap().abs().unwrap().max_all().unwrap();
    let err = err.to_dtype(candle_core::DType::F64).unwrap().to_scalar::<f64>().unwrap();
    assert!(err < 1e-9, "max error {err}");
}

#[test]
fn equals_candle_for_plain_transposed_and_narrowed_operands() {
    let dev = Device::Cpu;
    let a = Tensor::randn(0f64, 1.0, (300, 40), &dev).unwrap();
    let w = Tensor::randn(0f64, 1.0, (90, 40), &dev).unwrap();
    // a·wᵀ, a·(row block of w)ᵀ, aᵀ·a, a narrowed in rows.
    let cases = [
        (a.clone(), w.t().unwrap()),
        (a.clone(), w.narrow(0, 30, 20).unwrap().t().unwrap()),
        (a.t().unwrap(), a.clone()),
        (a.narrow(0, 7, 100).unwrap(), w.narrow(1, 0, 40).unwrap().t().unwrap()),
    ];
    for (x, y) in &cases {
        close(&neuromorph::model::kernels::gemm::matmul(x, y).unwrap(), &x.matmul(y).unwrap());
    }
    let (x, y) = (a.to_dtype(candle_core::DType::F32).unwrap(), w.to_dtype(candle_core::DType::F32).unwrap());
    let got = neuromorph::model::kernels::gemm::matmul(&x, &y.t().unwrap()).unwrap();
    let want = x.matmul(&y.t().unwrap()).unwrap();
    let err = (got - want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
    assert!(err < 1e-4, "f32 error {err}");
}

#[test]
#[should_panic(expected = "reaches element")]
fn an_operand_that_does_not_fit_its_slice_panics() {
    let (a, b) = ([1.0f64; 6], [1.0f64; 5]);
    neuromorph::model::kernels::gemm::product(
        2,
        2,
        3,
        neuromorph::model::kernels::gemm::Mat::rows(&a, 3),
        neuromorph::model::kernels::gemm::Mat::rows(&b, 2),
    );
}
