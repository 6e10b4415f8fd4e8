//! Features divided by their row norm, without an epsilon (as the official `match()`: a zero
//! row gives NaN there too), as one parallel node with the backward
//! ∂f = (∂y − y ⟨y, ∂y⟩) / ‖f‖ per row, norms and dot products accumulated in f64.

use candle_core::backend::BackendStorage;
use candle_core::{bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor, D};
use rayon::prelude::*;

use crate::model::error::Result;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Row-normalises features without an epsilon, as the official `match()` (a zero feature row
/// gives NaN there too). `f`: [n, C] → [n, C]. One parallel node with its backward
/// ∂f = (∂y − y ⟨y, ∂y⟩) / ‖f‖ per row; candle's version ([`normalize_rows_reference`]) is five
/// nodes, each a serial pass with a zero-filled gradient buffer and an add in the backward. Off
/// the CPU, the reference.
pub fn normalize_rows(f: &Tensor) -> Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(f.device()) {
        return normalize_rows_reference(f);
    }
    Ok(f.contiguous()?.apply_op1(NormalizeRows)?)
}

/// [`normalize_rows`] from candle ops (the reference path).
pub fn normalize_rows_reference(f: &Tensor) -> Result<Tensor> {
    Ok(f.broadcast_div(&f.sqr()?.sum_keepdim(D::Minus1)?.sqrt()?)?)
}

struct NormalizeRows;

fn norm<T: Elem>(r: &[T]) -> T {
    T::from_f64(r.iter().fold(0.0, |s, &v| s + (v * v).to_f64()).sqrt())
}

fn forward<T: Elem>(s: &CpuStorage, l: &Layout) -> candle_core::Result<CpuStorage> {
    let (_, c) = dims2(l, "normalize-rows", "features")?;
    let f = data::<T>(s, l, "normalize-rows")?;
    let mut out = f.to_vec();
    out.par_chunks_mut(c.max(1)).for_each(|r| {
        let k = norm(r);
        r.iter_mut().for_each(|v| *v /= k);
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for NormalizeRows {
    fn name(&self) -> &'static str {
        "normalize-rows"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        Ok((dispatch!(self.name(), s, forward(s, l))?, l.shape().clone()))
    }
    fn bwd(&self, f: &Tensor, _y: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(f.detach().contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &NormalizeRowsBwd)?))
    }
}

/// ∂f from (f, ∂y) for [`NormalizeRows`].
struct NormalizeRowsBwd;

fn backward<T: Elem>(sf: &CpuStorage, lf: &Layout, sg: &CpuStorage, lg: &Layout) -> candle_core::Result<CpuStorage> {
    let (_, c) = dims2(lf, "normalize-rows-bwd", "features")?;
    let (f, g) = (data::<T>(sf, lf, "normalize-rows-bwd")?, data::<T>(sg, lg, "normalize-rows-bwd")?);
    if f.len() != g.len() {
        bail!("normalize-rows-bwd: gradient of {} values for {} features", g.len(), f.len());
    }
    let mut out = g.to_vec();
    out.par_chunks_mut(c.max(1)).zip(f.par_chunks(c.max(1))).for_each(|(o, r)| {
        let k = norm(r).to_f64();
        // ⟨y, ∂y⟩ with y = f / ‖f‖, accumulated in f64 as the norm is.
        let dot = r.iter().zip(o.iter()).fold(0.0, |s, (&fv, &gv)| s + fv.to_f64() * gv.to_f64()) / k;
        for (ov, &fv) in o.iter_mut().zip(r) {
            *ov = T::from_f64((ov.to_f64() - fv.to_f64() / k * dot) / k);
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for NormalizeRowsBwd {
    fn name(&self) -> &'static str {
        "normalize-rows-bwd"
    }
    fn cpu_fwd(
        &self,
        sf: &CpuStorage,
        lf: &Layout,
        sg: &CpuStorage,
        lg: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        if sf.dtype() != sg.dtype() {
            bail!("normalize-rows-bwd: features {:?} and gradient {:?} differ in dtype", sf.dtype(), sg.dtype());
        }
        Ok((dispatch!(self.name(), sf, backward(sf, lf, sg, lg))?, lf.shape().clone()))
    }
}
