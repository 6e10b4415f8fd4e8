//! `x + 1 bᵀ` written in parallel; backward: the gradient itself and its column sums in one
//! row-major pass (`column_sum`; candle's broadcast backward reduces over dim 0, which is
//! slow on tall matrices).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp2, Layout, Shape, Tensor};

use super::column_sum::column_sum;
use crate::model::kernels::fill::filled;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Rows per parallel work item.
const ROWS: usize = 64;

/// `x + 1 bᵀ`. `x`: [N, H], `b`: [H]. Off the CPU, candle's broadcast add (also the reference).
pub fn add_bias(x: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(x.device()) {
        return x.broadcast_add(b);
    }
    x.contiguous()?.apply_op2(&b.contiguous()?, AddBias)
}

struct AddBias;

fn forward<T: Elem>(
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s1, l1, "add-bias")?;
    let b = data::<T>(s2, l2, "add-bias")?;
    // Written from x in parallel: a `to_vec` copy first would be one more single-threaded pass.
    let out = filled(x.len(), h * ROWS, |span, out| {
        for xr in x[span].chunks(h) {
            out.extend(xr.iter().zip(b).map(|(&xv, &bv)| xv + bv));
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for AddBias {
    fn name(&self) -> &'static str {
        "add-bias"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (n, h) = dims2(l1, self.name(), "x")?;
        if l2.shape().dims() != [h] {
            bail!("add-bias: bias {:?} for rows of {h}", l2.shape().dims());
        }
        let out = dispatch!(self.name(), s1, forward(s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((n, h))))
    }
    fn bwd(
        &self,
        _x: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let gb = column_sum(grad)?;
        Ok((Some(grad.clone()), Some(gb)))
    }
}
