//! `acc += v` in place and in parallel, for gradient sums that a backward owns alone (a backward
//! helper, no autograd).

use candle_core::{backend::BackendStorage, bail, CpuStorage, Layout, Tensor};
use rayon::prelude::*;

use crate::model::kernels::fill::ELEMS;
use crate::model::kernels::storage::{data, dispatch};
use crate::model::kernels::Elem;

/// `acc += v` in place and in parallel, both contiguous with the same shape. For gradient sums
/// that the backward owns alone (a fresh `acc` no other tensor shares).
pub(crate) fn add_assign(acc: &Tensor, v: &Tensor) -> candle_core::Result<()> {
    if acc.dims() != v.dims() || acc.dtype() != v.dtype() {
        bail!("add-assign: {:?} {:?} += {:?} {:?}", acc.dims(), acc.dtype(), v.dims(), v.dtype());
    }
    acc.inplace_op2(&v.contiguous()?, &AddAssign)
}

struct AddAssign;

fn forward<T: Elem>(d: &mut CpuStorage, dl: &Layout, s: &CpuStorage, sl: &Layout) -> candle_core::Result<()> {
    let v = data::<T>(s, sl, "add-assign")?;
    let Some((a, b)) = dl.contiguous_offsets() else { bail!("add-assign: accumulator must be contiguous") };
    let Some(acc) = T::storage_mut(d) else { bail!("add-assign: dtype mismatch") };
    acc[a..b].par_chunks_mut(ELEMS).zip(v.par_chunks(ELEMS)).for_each(|(o, s)| {
        for (o, &x) in o.iter_mut().zip(s) {
            *o += x;
        }
    });
    Ok(())
}

impl candle_core::InplaceOp2 for AddAssign {
    fn name(&self) -> &'static str {
        "add-assign"
    }
    fn cpu_fwd(&self, d: &mut CpuStorage, dl: &Layout, s: &CpuStorage, sl: &Layout) -> candle_core::Result<()> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        dispatch!(self.name(), s, forward(d, dl, s, sl))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    use crate::model::kernels::fill::ELEMS;

    #[test]
    fn adds_in_place_over_several_work_items_and_rejects_other_shapes() {
        let dev = Device::Cpu;
        for len in [7, ELEMS, 3 * ELEMS + 5] {
            let v = Tensor::randn(0f32, 1.0, (len, 1), &dev).unwrap();
            let acc = (v.clone() * 2.0).unwrap();
            super::add_assign(&acc, &v).unwrap();
            let want: Vec<f32> = (v.clone() * 3.0).unwrap().flatten_all().unwrap().to_vec1().unwrap();
            let got: Vec<f32> = acc.flatten_all().unwrap().to_vec1().unwrap();
            assert!(got.iter().zip(&want).all(|(a, b)| (a - b).abs() <= 1e-6 * b.abs().max(1.0)));
        }
        let acc = Tensor::zeros((3, 2), candle_core::DType::F32, &dev).unwrap();
        let wrong = Tensor::zeros((2, 3), candle_core::DType::F32, &dev).unwrap();
        assert!(super::add_assign(&acc, &wrong).is_err());
    }
}
