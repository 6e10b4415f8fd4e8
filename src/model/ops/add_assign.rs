//! `acc += v` in place and in parallel, for gradient sums that a backward owns alone (a backward
//! helper, no autograd).

use candle_core::{backend::BackendStorage, bail, CpuStorage, Layout, Tensor};
use rayon::prelude::*;

use crate::model::kernels::fill::ELEMS;
use crate::model::kernels::storage::{data, dispatch};
use crate::model::kernels::Elem;

/// `acc += v` in place and in parallel, both contiguous with the same shape. For gradient sums
/// that the backward owns alone (a fresh `acc` no other tensor shares).
pub fn add_assign(acc: &Tensor, v: &Tensor) -> candle_core::Result<()> {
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
