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

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device, Tensor};

    fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
        (a - b).unwrap().abs().unwrap().max_all().unwrap().to_dtype(DType::F64).unwrap().to_scalar::<f64>().unwrap()
    }

    #[test]
    fn soft_map_equals_softmax_of_the_product_both_ways_with_gradients() {
        let dev = Device::Cpu;
        // 37 columns: two full lanes of 16 and a tail.
        let a = candle_core::Var::randn(0f64, 1.0, (23, 5), &dev).unwrap();
        let b = candle_core::Var::randn(0f64, 1.0, (37, 5), &dev).unwrap();
        let w = Tensor::randn(0f64, 1.0, (23, 37), &dev).unwrap();
        let wt = Tensor::randn(0f64, 1.0, (37, 23), &dev).unwrap();
        let run = |fused: bool| {
            let (p, q) = if fused {
                (super::soft_map(&a, &b, 3.0).unwrap(), super::soft_map(&b, &a, 3.0).unwrap())
            } else {
                let s = (a.matmul(&b.t().unwrap()).unwrap() * 3.0).unwrap();
                (
                    candle_nn::ops::softmax(&s, 1).unwrap(),
                    candle_nn::ops::softmax(&s.t().unwrap().contiguous().unwrap(), 1).unwrap(),
                )
            };
            let loss = ((&p * &w).unwrap().sum_all().unwrap() + (&q * &wt).unwrap().sum_all().unwrap()).unwrap();
            let g = loss.backward().unwrap();
            (p, q, g.get(&a).unwrap().clone(), g.get(&b).unwrap().clone())
        };
        let (got, want) = (run(true), run(false));
        for (x, y, what) in
            [(&got.0, &want.0, "Π"), (&got.1, &want.1, "Π_inv"), (&got.2, &want.2, "∂a"), (&got.3, &want.3, "∂b")]
        {
            assert!(max_abs(x, y) < 1e-13, "{what} differs by {}", max_abs(x, y));
        }
    }

    #[test]
    fn bad_arguments_are_errors() {
        let dev = Device::Cpu;
        let a = Tensor::zeros((3, 4), DType::F32, &dev).unwrap();
        let b = Tensor::zeros((5, 3), DType::F32, &dev).unwrap();
        assert!(super::soft_map(&a, &b, 1.0).unwrap_err().to_string().contains("soft-map"));
        assert!(super::soft_map(&a, &a, -1.0).is_err());
    }
}
