//! relu(x) with PyTorch's backward g ∘ 1[x > 0] (0 at x = 0), both on all rayon threads: candle's
//! relu runs on the calling thread, and its backward is five passes there (zeros, comparison,
//! cast, product, gradient sum).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

use crate::model::kernels::fill::{filled, ELEMS};
use crate::model::kernels::storage::{data, dispatch};
use crate::model::kernels::{relu, Elem};

/// relu(x) with its backward g ∘ 1[x > 0], both in parallel. Other devices fall back to candle's
/// relu.
pub fn relu_parallel(x: &Tensor) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(x.device()) {
        return x.relu();
    }
    x.contiguous()?.apply_op1(Relu)
}

/// relu(x), detached and computed in parallel (the EdgeConv's saved relu(x)): [`relu_parallel`]
/// on a detached input, which records no graph node.
pub fn relu_detached(x: &Tensor) -> candle_core::Result<Tensor> {
    relu_parallel(&x.detach())
}

struct Relu;

fn forward<T: Elem>(s: &CpuStorage, l: &Layout) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s, l, "relu")?;
    let out = filled(x.len(), ELEMS, |span, out| out.extend(x[span].iter().map(|&v| relu(v))));
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let out = dispatch!(self.name(), s, forward(s, l))?;
        Ok((out, l.shape().clone()))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(grad.contiguous()?.apply_op2_no_bwd(&arg.contiguous()?, &ReluGrad)?))
    }
}

/// g ∘ 1[x > 0] from (g, x) for [`Relu`]'s backward.
struct ReluGrad;

fn backward<T: Elem>(sg: &CpuStorage, lg: &Layout, sx: &CpuStorage, lx: &Layout) -> candle_core::Result<CpuStorage> {
    let (g, x) = (data::<T>(sg, lg, "relu-grad")?, data::<T>(sx, lx, "relu-grad")?);
    if g.len() != x.len() {
        bail!("relu-grad: gradient of {} values for an input of {}", g.len(), x.len());
    }
    let out = filled(g.len(), ELEMS, |span, out| {
        out.extend(g[span.clone()].iter().zip(&x[span]).map(|(&gv, &xv)| if xv > T::ZERO { gv } else { T::ZERO }))
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "relu-grad"
    }
    fn cpu_fwd(
        &self,
        sg: &CpuStorage,
        lg: &Layout,
        sx: &CpuStorage,
        lx: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let out = dispatch!(self.name(), sg, backward(sg, lg, sx, lx))?;
        Ok((out, lg.shape().clone()))
    }
}
