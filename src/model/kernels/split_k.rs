//! aᵀ·b for tall a and b (a: [K, M], b: [K, N], K ≫ M, N): the weight gradients of the
//! EdgeConvs (K = edges or vertices, M, N ≤ 256).
//!
//! The GEMM behind candle splits its work over blocks of M and N only, so with M = N = 128 one
//! thread does most of the K = 12,000-long reduction, well below the rate of the same FLOPs as
//! [K, 128]×[128, 128] (benches/README.md). Splitting K into one slice per thread and summing the
//! [M, N] partials restores the rate.

use candle_core::Tensor;
use rayon::prelude::*;

/// Fewer rows than this per slice and the partial sums cost more than the split gains (K = n =
/// 2000 vertices still gains from a split in two).
const MIN_ROWS_PER_SLICE: usize = 512;

/// aᵀ b, `a`: [K, M], `b`: [K, N] → [M, N]. Works on any device; splits only on the CPU.
pub fn matmul_tn(a: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let k = a.dim(0)?;
    let slices = (k / MIN_ROWS_PER_SLICE).min(rayon::current_num_threads());
    if slices < 2 || !super::portable::kernels_serve(a.device()) {
        return super::gemm::matmul(&a.t()?, b);
    }
    let step = k.div_ceil(slices);
    let parts = (0..slices)
        .into_par_iter()
        .map(|s| {
            let (lo, len) = (s * step, step.min(k - s * step));
            super::gemm::matmul(&a.narrow(0, lo, len)?.t()?, &b.narrow(0, lo, len)?)
        })
        .collect::<candle_core::Result<Vec<_>>>()?;
    let mut sum = parts[0].clone();
    for p in &parts[1..] {
        sum = (sum + p)?;
    }
    Ok(sum)
}
