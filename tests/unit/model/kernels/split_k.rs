//! Unit tests of `src/model/kernels/split_k.rs`.

use candle_core::{DType, Device, Tensor};

#[test]
fn split_equals_unsplit_in_f64() {
    let dev = Device::Cpu;
    for k in [5usize, 2048, 4100, 9001] {
        let a = Tensor::randn(0f64, 1.0, (k, 7), &dev).unwrap();
        let b = Tensor::randn(0f64, 1.0, (k, 3), &dev).unwrap();
        let want = a.t().unwrap().matmul(&b).unwrap();
        let got = neuromorph::model::kernels::split_k::matmul_tn(&a, &b).unwrap();
        assert_eq!(got.dims(), &[7, 3]);
        let err = (&got - &want).unwrap().abs().unwrap().max_all().unwrap();
        let scale = want.abs().unwrap().max_all().unwrap();
        let (err, scale) = (err.to_scalar::<f64>().unwrap(), scale.to_scalar::<f64>().unwrap());
        assert!(err <= 1e-12 * scale, "k = {k}: {err} vs scale {scale}");
        assert_eq!(got.dtype(), DType::F64);
    }
}
