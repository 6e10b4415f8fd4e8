//! The matcher's softmaxes as candle custom ops (CPU, f32 and f64), each with its backward.
//!
//! | op | forward | backward |
//! |---|---|---|
//! | [`softmax_rows`] | row softmax of scale·S, max-subtracted | ∂S = scale·Π∘(g − Σ_row g∘Π) |
//! | [`soft_map`] | Π = softmax_rows(σ·A Bᵀ) in one node | ∂S as above, then ∂A = ∂S B, ∂B = ∂Sᵀ A |
//!
//! [`soft_map`] exists because the [n, m] scores are the largest tensors of a pair (16 MB at n =
//! 2000) and candle's backward zero-fills and adds a gradient buffer for every node it passes:
//! scores, softmax, transpose and copy were four such nodes per direction, each pass single
//! threaded. As one node, only Π itself carries a gradient buffer, and Π_inv is computed from the
//! product B Aᵀ (one more GEMM, 1 GFLOP) instead of a strided transpose of the scores.
//!
//! Both flush subnormal outputs and gradients to 0 (a change below 1.2·10⁻³⁸ for f32): Π =
//! softmax(100·S) is mostly such weights, and every later product with Π would pay for them.

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, DType, Layout, Shape, Tensor};
use rayon::prelude::*;

use super::ops::{data, dims2, dispatch, Elem};

/// Lanes of the chunked reductions: one AVX-512 register of f32. Splitting the row into this many
/// partial sums (maxima) lets the compiler vectorise loops that strict IEEE order would keep scalar.
const LANES: usize = 16;

fn row_max<T: Elem>(r: &[T]) -> T {
    let mut acc = [r[0]; LANES];
    let chunks = r.chunks_exact(LANES);
    let tail = chunks.remainder();
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a = if v > *a { v } else { *a };
        }
    }
    let mut m = acc[0];
    for &v in acc[1..].iter().chain(tail) {
        m = if v > m { v } else { m };
    }
    m
}

fn dot<T: Elem>(x: &[T], y: &[T]) -> T {
    let mut acc = [T::ZERO; LANES];
    let (cx, cy) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let (tx, ty) = (cx.remainder(), cy.remainder());
    for (a, b) in cx.zip(cy) {
        for ((s, &u), &v) in acc.iter_mut().zip(a).zip(b) {
            *s += u * v;
        }
    }
    let mut s = T::ZERO;
    for v in acc {
        s += v;
    }
    for (&u, &v) in tx.iter().zip(ty) {
        s += u * v;
    }
    s
}

fn sum<T: Elem>(x: &[T]) -> T {
    let mut acc = [T::ZERO; LANES];
    let c = x.chunks_exact(LANES);
    let tail = c.remainder();
    for ch in c {
        for (s, &v) in acc.iter_mut().zip(ch) {
            *s += v;
        }
    }
    let mut s = T::ZERO;
    for &v in acc.iter().chain(tail) {
        s += v;
    }
    s
}

/// `row` ← softmax(k·row), max-subtracted, flushed. k > 0, so max(k·v) = k·max(v) exactly.
fn softmax_row<T: Elem>(row: &mut [T], k: T) {
    let m = row_max(row) * k;
    for v in row.iter_mut() {
        let mut z = *v * k;
        z -= m;
        *v = z.exp();
    }
    let s = sum(row);
    for v in row.iter_mut() {
        *v = (*v / s).flush();
    }
}

/// One row of the backward: o = k·y∘(g − y·g), flushed.
fn softmax_row_bwd<T: Elem>(o: &mut [T], y: &[T], g: &[T], k: T) {
    let d = dot(y, g);
    for ((ov, &yv), &gv) in o.iter_mut().zip(y).zip(g) {
        let mut t = gv;
        t -= d;
        *ov = (yv * t * k).flush();
    }
}

/// ∂S [R, C] of a row softmax from its result `y` and output gradient `g`.
fn backward<T: Elem>(y: &[T], g: &[T], c: usize, k: f64) -> Vec<T> {
    let k = T::from_f64(k);
    let mut out = vec![T::ZERO; y.len()];
    out.par_chunks_mut(c)
        .zip(y.par_chunks(c).zip(g.par_chunks(c)))
        .for_each(|(o, (yr, gr))| softmax_row_bwd(o, yr, gr, k));
    out
}

/// ∂S as a tensor, from Π (`res`) and its gradient. No autograd.
fn backward_tensor(res: &Tensor, grad: &Tensor, scale: f64) -> candle_core::Result<Tensor> {
    res.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &SoftmaxBwd(scale))
}

// ---------------------------------------------------------------------------------------------
// softmax_rows

/// Row softmax of `scale · s`, max-subtracted, in one pass per row. `s`: [R, C] → [R, C].
/// Equal to `candle_nn::ops::softmax(&(s * scale), 1)` up to rounding, with a fused backward,
/// except that subnormal outputs and gradients are flushed to 0. `scale` > 0. Off the CPU, the
/// candle ops.
pub fn softmax_rows(s: &Tensor, scale: f64) -> candle_core::Result<Tensor> {
    if !s.device().is_cpu() {
        return candle_nn::ops::softmax(&(s * scale)?, 1);
    }
    if scale.is_nan() || scale <= 0.0 {
        bail!("softmax-rows: scale {scale} must be positive");
    }
    s.contiguous()?.apply_op1(SoftmaxRows(scale))
}

struct SoftmaxRows(f64);

fn rows_fwd<T: Elem>(s: &CpuStorage, l: &Layout, c: usize, scale: f64) -> candle_core::Result<CpuStorage> {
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
        let (r, c) = dims2(l, self.name(), "scores")?;
        if c == 0 {
            bail!("softmax-rows: rows of length 0");
        }
        let out = dispatch!(self.name(), s, rows_fwd(s, l, c, self.0))?;
        Ok((out, Shape::from((r, c))))
    }
    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(backward_tensor(res, grad, self.0)?))
    }
}

struct SoftmaxBwd(f64);

fn bwd_kernel<T: Elem>(
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    c: usize,
    scale: f64,
) -> candle_core::Result<CpuStorage> {
    let y = data::<T>(s1, l1, "softmax-bwd")?;
    let g = data::<T>(s2, l2, "softmax-bwd")?;
    Ok(T::to_cpu_storage_owned(backward(y, g, c, scale)))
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
        let (r, c) = dims2(l1, self.name(), "result")?;
        if l2.shape() != l1.shape() {
            bail!("softmax-bwd: gradient {:?} for a result {:?}", l2.shape(), l1.shape());
        }
        let out = dispatch!(self.name(), s1, bwd_kernel(s1, l1, s2, l2, c, self.0))?;
        Ok((out, Shape::from((r, c))))
    }
}

// ---------------------------------------------------------------------------------------------
// soft_map

/// Π = softmax_rows(σ · a bᵀ) [n, m] for `a` [n, C], `b` [m, C] (the matcher's row-normalised
/// features), as one autograd node: the scores exist only inside it. Swapping the arguments gives
/// Π_inv = softmax_cols(σ · a bᵀ)ᵀ. `sigma` > 0. Off the CPU, candle ops with the same value.
pub fn soft_map(a: &Tensor, b: &Tensor, sigma: f64) -> candle_core::Result<Tensor> {
    if !a.device().is_cpu() {
        return softmax_rows(&a.matmul(&b.t()?)?, sigma);
    }
    if sigma.is_nan() || sigma <= 0.0 {
        bail!("soft-map: sigma {sigma} must be positive");
    }
    a.contiguous()?.apply_op2(&b.contiguous()?, SoftMap(sigma))
}

struct SoftMap(f64);

fn map_fwd<T: Elem + 'static>(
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
    // SAFETY: a is [n, c] row-major (row stride c) and bᵀ reads b [m, c] row-major as [c, m]
    // (row stride 1, column stride c); both lengths were checked just above.
    let mut s = unsafe { super::gemm::product(n, m, c, (a.as_ptr(), c as isize, 1), (b.as_ptr(), 1, c as isize)) };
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
        let ((n, c), (m, c2)) = (dims2(la, self.name(), "a")?, dims2(lb, self.name(), "b")?);
        if c != c2 || sa.dtype() != sb.dtype() || n == 0 || m == 0 || c == 0 {
            bail!("soft-map: a {:?} and b {:?} do not fit (same width and dtype, n, m, C > 0)", la.dims(), lb.dims());
        }
        let out = dispatch!(self.name(), sa, map_fwd(sa, la, sb, lb, (n, m, c), self.0))?;
        Ok((out, Shape::from((n, m))))
    }
    fn bwd(
        &self,
        a: &Tensor,
        b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let gs = backward_tensor(res, grad, self.0)?;
        let ga = super::gemm::matmul(&gs, &b.detach())?;
        let gb = super::gemm::matmul(&gs.t()?, &a.detach())?;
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
    fn f32_rows_agree_with_candle_and_sum_to_one() {
        let dev = Device::Cpu;
        let s = Tensor::randn(0f32, 1.0, (40, 2000), &dev).unwrap();
        let ours = super::softmax_rows(&s, 100.0).unwrap();
        let theirs = candle_nn::ops::softmax(&(&s * 100.0).unwrap(), 1).unwrap();
        // Relative to the row maximum (≥ 1/2000): the fast exp is within 2 ulp.
        assert!(max_abs(&ours, &theirs) < 1e-6, "{}", max_abs(&ours, &theirs));
        let sums = ours.sum(1).unwrap().to_vec1::<f32>().unwrap();
        assert!(sums.iter().all(|s| (s - 1.0).abs() < 1e-5), "{sums:?}");
    }

    #[test]
    fn bad_arguments_are_errors() {
        let dev = Device::Cpu;
        let a = Tensor::zeros((3, 4), DType::F32, &dev).unwrap();
        let b = Tensor::zeros((5, 3), DType::F32, &dev).unwrap();
        assert!(super::soft_map(&a, &b, 1.0).unwrap_err().to_string().contains("soft-map"));
        assert!(super::soft_map(&a, &a, -1.0).is_err());
        assert!(super::softmax_rows(&a, 0.0).is_err());
    }
}
