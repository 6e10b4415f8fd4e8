//! Row softmax of scale·S as one node: forward max-subtracted, backward
//! ∂S = scale·Π∘(g − Σ_row g∘Π), both flushing subnormals to 0 (`kernels::softmax`).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::model::kernels::softmax::{softmax_row, softmax_rows_bwd};
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Row softmax of `scale · s`, max-subtracted, in one pass per row. `s`: [R, C] → [R, C].
/// Equal to `candle_nn::ops::softmax(&(s * scale), 1)` up to rounding, with a fused backward,
/// except that subnormal outputs and gradients are flushed to 0. `scale` > 0. Off the CPU, the
/// candle ops.
pub fn softmax_rows(s: &Tensor, scale: f64) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(s.device()) {
        return candle_nn::ops::softmax(&(s * scale)?, 1);
    }
    if scale.is_nan() || scale <= 0.0 {
        bail!("softmax-rows: scale {scale} must be positive");
    }
    s.contiguous()?.apply_op1(SoftmaxRows(scale))
}

/// ∂S of a row softmax of scale·S as a tensor, from its result Π (`res`) and gradient. No autograd.
pub(crate) fn softmax_rows_grad(res: &Tensor, grad: &Tensor, scale: f64) -> candle_core::Result<Tensor> {
    res.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &SoftmaxBwd(scale))
}

struct SoftmaxRows(f64);

fn forward<T: Elem>(s: &CpuStorage, l: &Layout, c: usize, scale: f64) -> candle_core::Result<CpuStorage> {
    let mut out = data::<T>(s, l, "softmax-rows")?.to_vec();
    let k = T::from_f64(scale);
    out.par_chunks_mut(c).for_each(|r| softmax_row(r, k));
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for SoftmaxRows {
    fn name(&self) -> &'static str {
        "softmax-rows"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (r, c) = dims2(l, self.name(), "scores")?;
        if c == 0 {
            bail!("softmax-rows: rows of length 0");
        }
        let out = dispatch!(self.name(), s, forward(s, l, c, self.0))?;
        Ok((out, Shape::from((r, c))))
    }
    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(softmax_rows_grad(res, grad, self.0)?))
    }
}

struct SoftmaxBwd(f64);

fn backward<T: Elem>(
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    c: usize,
    scale: f64,
) -> candle_core::Result<CpuStorage> {
    let y = data::<T>(s1, l1, "softmax-bwd")?;
    let g = data::<T>(s2, l2, "softmax-bwd")?;
    Ok(T::to_cpu_storage_owned(softmax_rows_bwd(y, g, c, scale)))
}

impl CustomOp2 for SoftmaxBwd {
    fn name(&self) -> &'static str {
        "softmax-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (r, c) = dims2(l1, self.name(), "result")?;
        if l2.shape() != l1.shape() {
            bail!("softmax-bwd: gradient {:?} for a result {:?}", l2.shape(), l1.shape());
        }
        let out = dispatch!(self.name(), s1, backward(s1, l1, s2, l2, c, self.0))?;
        Ok((out, Shape::from((r, c))))
    }
}
