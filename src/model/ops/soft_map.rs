//! Π = softmax_rows(σ·A Bᵀ) as one node, the scores existing only inside it; backward ∂S as the
//! row softmax's, then ∂A = ∂S B, ∂B = ∂Sᵀ A.
//!
//! The [n, m] scores are the largest tensors of a pair (16 MB at n = 2000), and candle's backward
//! zero-fills and adds a gradient buffer for every node it passes: scores, softmax, transpose and
//! copy were four such nodes per direction, each pass single threaded. As one node, only Π itself
//! carries a gradient buffer, and Π_inv is computed from the product B Aᵀ (one more GEMM) instead
//! of a strided transpose of the scores.

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use super::softmax_rows::{softmax_rows, softmax_rows_grad};
use crate::model::kernels::gemm::{self, Mat};
use crate::model::kernels::softmax::softmax_row;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Π = softmax_rows(σ · a bᵀ) [n, m] for `a` [n, C], `b` [m, C] (the matcher's row-normalised
/// features), as one autograd node: the scores exist only inside it. Swapping the arguments gives
/// Π_inv = softmax_cols(σ · a bᵀ)ᵀ. `sigma` > 0. Off the CPU, candle ops with the same value.
pub fn soft_map(a: &Tensor, b: &Tensor, sigma: f64) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(a.device()) {
        return softmax_rows(&a.matmul(&b.t()?)?, sigma);
    }
    if sigma.is_nan() || sigma <= 0.0 {
        bail!("soft-map: sigma {sigma} must be positive");
    }
    a.contiguous()?.apply_op2(&b.contiguous()?, SoftMap(sigma))
}

struct SoftMap(f64);

fn forward<T: Elem + 'static>(
    sa: &CpuStorage,
    la: &Layout,
    sb: &CpuStorage,
    lb: &Layout,
    (n, m, c): (usize, usize, usize),
    sigma: f64,
) -> candle_core::Result<CpuStorage> {
    let (a, b) = (data::<T>(sa, la, "soft-map")?, data::<T>(sb, lb, "soft-map")?);
    if a.len() != n * c || b.len() != m * c {
        bail!("soft-map: {} and {} values for [{n}, {c}] and [{m}, {c}]", a.len(), b.len());
    }
    // a is [n, c] row-major, and bᵀ reads b [m, c] row-major as [c, m].
    let mut s = gemm::product(n, m, c, Mat::rows(a, c), Mat::t_of_rows(b, c));
    let k = T::from_f64(sigma);
    s.par_chunks_mut(m).for_each(|r| softmax_row(r, k));
    Ok(T::to_cpu_storage_owned(s))
}

impl CustomOp2 for SoftMap {
    fn name(&self) -> &'static str {
        "soft-map"
    }
    fn cpu_fwd(
        &self,
        sa: &CpuStorage,
        la: &Layout,
        sb: &CpuStorage,
        lb: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let ((n, c), (m, c2)) = (dims2(la, self.name(), "a")?, dims2(lb, self.name(), "b")?);
        if c != c2 || sa.dtype() != sb.dtype() || n == 0 || m == 0 || c == 0 {
            bail!("soft-map: a {:?} and b {:?} do not fit (same width and dtype, n, m, C > 0)", la.dims(), lb.dims());
        }
        let out = dispatch!(self.name(), sa, forward(sa, la, sb, lb, (n, m, c), self.0))?;
        Ok((out, Shape::from((n, m))))
    }
    fn bwd(
        &self,
        a: &Tensor,
        b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let gs = softmax_rows_grad(res, grad, self.0)?;
        let ga = gemm::matmul(&gs, &b.detach())?;
        let gb = gemm::matmul(&gs.t()?, &a.detach())?;
        Ok((Some(ga), Some(gb)))
    }
}
