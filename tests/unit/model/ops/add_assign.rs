//! Unit tests of `src/model/ops/add_assign.rs`.

use candle_core::{Device, Tensor};

use neuromorph::model::kernels::fill::ELEMS;

#[test]
fn adds_in_place_over_several_work_items_and_rejects_other_shapes() {
    let dev = Device::Cpu;
    for len in [7, ELEMS, 3 * ELEMS + 5] {
        let v = Tensor::randn(0f32, 1.0, (len, 1), &dev).unwrap();
        let acc = (v.clone() * 2.0).unwrap();
        neuromorph::model::ops::add_assign::add_assign(&acc, &v).unwrap();
        let want: Vec<f32> = (v.clone() * 3.0).unwrap().flatten_all().unwrap().to_vec1().unwrap();
        let got: Vec<f32> = acc.flatten_all().unwrap().to_vec1().unwrap();
        assert!(got.iter().zip(&want).all(|(a, b)| (a - b).abs() <= 1e-6 * b.abs().max(1.0)));
    }
    let acc = Tensor::zeros((3, 2), candle_core::DType::F32, &dev).unwrap();
    let wrong = Tensor::zeros((2, 3), candle_core::DType::F32, &dev).unwrap();
    assert!(neuromorph::model::ops::add_assign::add_assign(&acc, &wrong).is_err());
}
