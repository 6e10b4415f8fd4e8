//! Fused EdgeConv kernels as candle custom ops (CPU, f32 and f64), each with an exact backward.
//!
//! candle has no scatter-max, and a chain of small candle ops over the [E, H] edge tensors costs
//! one allocation and one memory pass per op; these kernels do each edge stage in one pass:
//!
//! | op | forward | backward |
//! |---|---|---|
//! | [`segment_max`] | out_i = max_{e→i} M_e (0 if no edge) | gradient to the first argmax |
//! | [`gather_diff_relu`] | D_e = relu(x_src − x_dst) | scatter ± to both endpoints |
//! | [`edge_hidden`] | H_e = relu(P_{e mod E_P} + u_dst) | mask, segment sum, frame sum |
//! | [`segment_max_plus`] | out_i = A_i + max_{e→i}(Q_e + B_src) (0 if no edge) | first argmax |
//! | [`add_bias`] | x + 1bᵀ | column sums in one row-major pass |
//!
//! Ties in a max send the whole gradient to the first maximal edge in CSR order (as PyG with
//! torch_scatter does); the graph is deduplicated, so ties are between distinct messages only.
//! All inputs must be contiguous (the wrappers make them so). The kernels are CPU-only; off the
//! CPU, `segment_max` and `add_bias` fall back to candle ops, and the network
//! runs its reference path (see `network::NeuroMorph`); the other kernels would return
//! candle's "no cuda implementation" error.

use std::sync::Arc;

use candle_core::{
    backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Shape, Tensor, WithDType,
};
use rayon::prelude::*;

use super::graph::Csr;

/// Scalar types the kernels run in.
pub trait Elem:
    WithDType
    + PartialOrd
    + std::ops::AddAssign
    + std::ops::SubAssign
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::DivAssign
    + Send
    + Sync
{
    const ZERO: Self;
    fn exp(self) -> Self;
    /// self·a + b: one fused multiply-add where the build targets FMA (the native build does),
    /// else a multiply and an add (`mul_add` without hardware FMA is a slow libm call).
    fn mul_add_fast(self, a: Self, b: Self) -> Self;
    /// `self`, or 0 when it is subnormal. x86 arithmetic on subnormals is ~10× slower, and every
    /// later product with such a matrix pays for it; the change is below the smallest normal.
    fn flush(self) -> Self;
    /// The storage's data when it holds this type (for in-place kernels; candle has no mutable
    /// slice accessor).
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]>;
}
impl Elem for f32 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn mul_add_fast(self, a: Self, b: Self) -> Self {
        #[cfg(target_feature = "fma")]
        return self.mul_add(a, b);
        #[cfg(not(target_feature = "fma"))]
        return self * a + b;
    }
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]> {
        match s {
            CpuStorage::F32(v) => Some(v),
            _ => None,
        }
    }
    #[inline(always)]
    fn flush(self) -> Self {
        if self.abs() < f32::MIN_POSITIVE {
            0.0
        } else {
            self
        }
    }
    /// [`super::fast_exp::exp_f32`] (vectorisable; 0 where the value would be subnormal).
    #[inline(always)]
    fn exp(self) -> Self {
        super::fast_exp::exp_f32(self)
    }
}
impl Elem for f64 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn mul_add_fast(self, a: Self, b: Self) -> Self {
        #[cfg(target_feature = "fma")]
        return self.mul_add(a, b);
        #[cfg(not(target_feature = "fma"))]
        return self * a + b;
    }
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]> {
        match s {
            CpuStorage::F64(v) => Some(v),
            _ => None,
        }
    }
    #[inline(always)]
    fn flush(self) -> Self {
        if self.abs() < f64::MIN_POSITIVE {
            0.0
        } else {
            self
        }
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
}

/// The contiguous data of a CPU storage under `l`.
pub(crate) fn data<'a, T: WithDType>(s: &'a CpuStorage, l: &Layout, op: &str) -> candle_core::Result<&'a [T]> {
    let d = s.as_slice::<T>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&d[a..b]),
        None => bail!("{op}: input must be contiguous"),
    }
}

pub(crate) fn dims2(l: &Layout, op: &str, what: &str) -> candle_core::Result<(usize, usize)> {
    match l.shape().dims() {
        [r, c] => Ok((*r, *c)),
        d => bail!("{op}: {what} must be 2-D, got shape {d:?}"),
    }
}

macro_rules! dispatch {
    ($op:expr, $s:expr, $f:ident ( $($arg:expr),* )) => {
        match $s.dtype() {
            DType::F32 => $f::<f32>($($arg),*),
            DType::F64 => $f::<f64>($($arg),*),
            d => bail!("{}: unsupported dtype {d:?} (f32 or f64)", $op),
        }
    };
}
pub(crate) use dispatch;

#[inline]
fn relu<T: Elem>(v: T) -> T {
    if v > T::ZERO {
        v
    } else {
        T::ZERO
    }
}

/// First argmax per (target, channel) of `val(e, c)` over the target's edges; `u32::MAX` if none.
fn argmax_rows<T: Elem>(csr: &Csr, h: usize, val: impl Fn(usize, usize) -> T + Sync) -> Vec<u32> {
    let mut arg = vec![u32::MAX; csr.n * h];
    arg.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        let seg = csr.seg(i);
        if seg.is_empty() {
            return;
        }
        let mut best: Vec<T> = (0..h).map(|c| val(seg.start, c)).collect();
        row.iter_mut().for_each(|a| *a = seg.start as u32);
        for e in seg.start + 1..seg.end {
            for c in 0..h {
                let v = val(e, c);
                // Branch-free selects: the comparisons are data-dependent coin flips.
                let gt = v > best[c];
                best[c] = if gt { v } else { best[c] };
                row[c] = if gt { e as u32 } else { row[c] };
            }
        }
    });
    arg
}

// ---------------------------------------------------------------------------------------------
// segment_max

/// Channel-wise max of edge messages over each target's incoming edges.
/// `messages`: [E, H] in CSR edge order of `csr`; returns [n, H]; a target without edges gets 0.
/// Off the CPU this runs [`segment_max_portable`].
pub fn segment_max(messages: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    if !messages.device().is_cpu() {
        return segment_max_portable(messages, csr);
    }
    messages.contiguous()?.apply_op1(SegmentMax(csr.clone()))
}

/// [`segment_max`] from candle ops only (any device): the messages gathered into a neighbour
/// table padded with −∞ (never with repeated neighbours, which would tie), `max` over the table,
/// 0 for targets without edges. candle's `max` backward gives the gradient to every tied entry;
/// between distinct real messages ties have probability zero.
pub fn segment_max_portable(messages: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    let (e, h) = messages.dims2()?;
    if e != csr.n_edges() {
        bail!("segment-max: {e} messages for a graph with {} edges", csr.n_edges());
    }
    let k = (0..csr.n).map(|i| csr.seg(i).len()).max().unwrap_or(0).max(1);
    let mut idx = vec![e as u32; csr.n * k];
    let mut has = vec![0u8; csr.n];
    for i in 0..csr.n {
        for (s, ed) in csr.seg(i).enumerate() {
            idx[i * k + s] = ed as u32;
        }
        has[i] = u8::from(!csr.seg(i).is_empty());
    }
    let dev = messages.device();
    let pad = Tensor::full(f32::NEG_INFINITY, (1, h), dev)?.to_dtype(messages.dtype())?;
    let ext = Tensor::cat(&[messages, &pad], 0)?;
    let idx = Tensor::from_vec(idx, csr.n * k, dev)?;
    let m = ext.index_select(&idx, 0)?.reshape((csr.n, k, h))?.max(1)?;
    let has = Tensor::from_vec(has, (csr.n, 1), dev)?.broadcast_as((csr.n, h))?;
    has.where_cond(&m, &m.zeros_like()?)
}

struct SegmentMax(Arc<Csr>);

fn segment_max_fwd<T: Elem>(csr: &Csr, m: &[T], h: usize) -> CpuStorage {
    let mut out = vec![T::ZERO; csr.n * h];
    out.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        let seg = csr.seg(i);
        if seg.is_empty() {
            return;
        }
        row.copy_from_slice(&m[seg.start * h..(seg.start + 1) * h]);
        for e in seg.start + 1..seg.end {
            for (o, &v) in row.iter_mut().zip(&m[e * h..(e + 1) * h]) {
                *o = if v > *o { v } else { *o };
            }
        }
    });
    T::to_cpu_storage_owned(out)
}

impl CustomOp1 for SegmentMax {
    fn name(&self) -> &'static str {
        "segment-max"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l, self.name(), "messages")?;
        if e != self.0.n_edges() {
            bail!("segment-max: {e} messages for a graph with {} edges", self.0.n_edges());
        }
        let out = dispatch!(self.name(), s, segment_max_fwd_dyn(&self.0, s, l, h))?;
        Ok((out, Shape::from((self.0.n, h))))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(&grad.contiguous()?, &SegmentMaxBwd(self.0.clone()))?))
    }
}

fn segment_max_fwd_dyn<T: Elem>(csr: &Csr, s: &CpuStorage, l: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
    Ok(segment_max_fwd::<T>(csr, data::<T>(s, l, "segment-max")?, h))
}

struct SegmentMaxBwd(Arc<Csr>);

fn segment_max_bwd<T: Elem>(
    csr: &Csr,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let m = data::<T>(s1, l1, "segment-max-bwd")?;
    let g = data::<T>(s2, l2, "segment-max-bwd")?;
    let arg = argmax_rows::<T>(csr, h, |e, c| m[e * h + c]);
    let mut out = vec![T::ZERO; csr.n_edges() * h];
    out.par_chunks_mut(h).enumerate().for_each(|(e, row)| {
        let i = csr.dst[e] as usize;
        for c in 0..h {
            if arg[i * h + c] == e as u32 {
                row[c] = g[i * h + c];
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for SegmentMaxBwd {
    fn name(&self) -> &'static str {
        "segment-max-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "messages")?;
        let out = dispatch!(self.name(), s1, segment_max_bwd(&self.0, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e, h))))
    }
}

// ---------------------------------------------------------------------------------------------
// gather_diff_relu

/// relu(x_src − x_dst) for every edge. `x`: [n, C]; returns [E, C] in CSR edge order.
pub fn gather_diff_relu(x: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(GatherDiffRelu(csr.clone()))
}

struct GatherDiffRelu(Arc<Csr>);

fn gdr_fwd<T: Elem>(csr: &Csr, s: &CpuStorage, l: &Layout, c: usize) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s, l, "gather-diff-relu")?;
    let mut out = vec![T::ZERO; csr.n_edges() * c];
    out.par_chunks_mut(c).enumerate().for_each(|(e, row)| {
        let (j, i) = (csr.src[e] as usize, csr.dst[e] as usize);
        let (xj, xi) = (&x[j * c..(j + 1) * c], &x[i * c..(i + 1) * c]);
        for k in 0..c {
            row[k] = relu(xj[k] - xi[k]);
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for GatherDiffRelu {
    fn name(&self) -> &'static str {
        "gather-diff-relu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (n, c) = dims2(l, self.name(), "x")?;
        if n != self.0.n {
            bail!("gather-diff-relu: {n} rows for a graph with {} vertices", self.0.n);
        }
        let out = dispatch!(self.name(), s, gdr_fwd(&self.0, s, l, c))?;
        Ok((out, Shape::from((self.0.n_edges(), c))))
    }
    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(res.apply_op2_no_bwd(&grad.contiguous()?, &GatherDiffReluBwd(self.0.clone()))?))
    }
}

struct GatherDiffReluBwd(Arc<Csr>);

fn gdr_bwd<T: Elem>(
    csr: &Csr,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    c: usize,
) -> candle_core::Result<CpuStorage> {
    let d = data::<T>(s1, l1, "gather-diff-relu-bwd")?;
    let g = data::<T>(s2, l2, "gather-diff-relu-bwd")?;
    let mut out = vec![T::ZERO; csr.n * c];
    out.par_chunks_mut(c).enumerate().for_each(|(v, row)| {
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let e = csr.src_edges[k] as usize;
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                *o += if dv > T::ZERO { gv } else { T::ZERO };
            }
        }
        for e in csr.seg(v) {
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                *o -= if dv > T::ZERO { gv } else { T::ZERO };
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for GatherDiffReluBwd {
    fn name(&self) -> &'static str {
        "gather-diff-relu-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (_, c) = dims2(l1, self.name(), "res")?;
        let out = dispatch!(self.name(), s1, gdr_bwd(&self.0, s1, l1, s2, l2, c))?;
        Ok((out, Shape::from((self.0.n, c))))
    }
}

// ---------------------------------------------------------------------------------------------
// edge_hidden

/// relu(P_{e mod E_P} + u_dst(e)) for every edge of `csr` (the T-fold replicated graph when
/// `frames` = T > 1: a time-invariant P of E_P = E/T rows is shared by all frames).
/// `p`: [E_P, H]; `u`: [n, H]; returns [E, H].
pub fn edge_hidden(p: &Tensor, u: &Tensor, csr: &Arc<Csr>, frames: usize) -> candle_core::Result<Tensor> {
    p.contiguous()?.apply_op2(&u.contiguous()?, EdgeHidden { csr: csr.clone(), frames })
}

struct EdgeHidden {
    csr: Arc<Csr>,
    frames: usize,
}

fn eh_fwd<T: Elem>(
    csr: &Csr,
    ep: usize,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let p = data::<T>(s1, l1, "edge-hidden")?;
    let u = data::<T>(s2, l2, "edge-hidden")?;
    let mut out = vec![T::ZERO; csr.n_edges() * h];
    out.par_chunks_mut(h).enumerate().for_each(|(e, row)| {
        let i = csr.dst[e] as usize;
        let pe = e % ep;
        for ((o, &a), &b) in row.iter_mut().zip(&p[pe * h..(pe + 1) * h]).zip(&u[i * h..(i + 1) * h]) {
            *o = relu(a + b);
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for EdgeHidden {
    fn name(&self) -> &'static str {
        "edge-hidden"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (ep, h) = dims2(l1, self.name(), "p")?;
        let (n, h2) = dims2(l2, self.name(), "u")?;
        let e = self.csr.n_edges();
        if h != h2 || n != self.csr.n || ep * self.frames != e {
            bail!(
                "edge-hidden: p {ep}×{h}, u {n}×{h2} do not fit a graph of {} vertices, {e} edges, {} frames",
                self.csr.n,
                self.frames
            );
        }
        let out = dispatch!(self.name(), s1, eh_fwd(&self.csr, ep, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e, h))))
    }
    fn bwd(
        &self,
        arg1: &Tensor,
        _arg2: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let ep = arg1.dim(0)?;
        let packed =
            res.apply_op2_no_bwd(&grad.contiguous()?, &EdgeHiddenBwd { csr: self.csr.clone(), frames: self.frames })?;
        Ok((Some(packed.narrow(0, 0, ep)?), Some(packed.narrow(0, ep, self.csr.n)?)))
    }
}

struct EdgeHiddenBwd {
    csr: Arc<Csr>,
    frames: usize,
}

fn eh_bwd<T: Elem>(
    csr: &Csr,
    frames: usize,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let r = data::<T>(s1, l1, "edge-hidden-bwd")?;
    let g = data::<T>(s2, l2, "edge-hidden-bwd")?;
    let e = csr.n_edges();
    let ep = e / frames;
    let mut out = vec![T::ZERO; (ep + csr.n) * h];
    let (gp, gu) = out.split_at_mut(ep * h);
    gp.par_chunks_mut(h).enumerate().for_each(|(e0, row)| {
        for f in 0..frames {
            let e = f * ep + e0;
            for (o, (&rv, &gv)) in row.iter_mut().zip(r[e * h..(e + 1) * h].iter().zip(&g[e * h..(e + 1) * h])) {
                *o += if rv > T::ZERO { gv } else { T::ZERO };
            }
        }
    });
    if frames == 1 {
        // ∂u is the segment sum of ∂P itself: one array to read instead of two.
        let gp: &[T] = gp;
        gu.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
            for e in csr.seg(i) {
                for (o, &gv) in row.iter_mut().zip(&gp[e * h..(e + 1) * h]) {
                    *o += gv;
                }
            }
        });
        return Ok(T::to_cpu_storage_owned(out));
    }
    gu.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        for e in csr.seg(i) {
            for (o, (&rv, &gv)) in row.iter_mut().zip(r[e * h..(e + 1) * h].iter().zip(&g[e * h..(e + 1) * h])) {
                *o += if rv > T::ZERO { gv } else { T::ZERO };
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for EdgeHiddenBwd {
    fn name(&self) -> &'static str {
        "edge-hidden-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "res")?;
        let out = dispatch!(self.name(), s1, eh_bwd(&self.csr, self.frames, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e / self.frames + self.csr.n, h))))
    }
}

// ---------------------------------------------------------------------------------------------
// segment_max_plus

/// out_i = A_i + max_{e→i} (Q_e + B_src(e)) channel-wise; a target without edges gets 0 (the
/// whole EdgeConv output of an isolated vertex is 0). `q`: [E, H]; `b`, `a`: [n, H]; returns [n, H].
pub fn segment_max_plus(q: &Tensor, b: &Tensor, a: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    q.contiguous()?.apply_op3(&b.contiguous()?, &a.contiguous()?, SegMaxPlus(csr.clone()))
}

struct SegMaxPlus(Arc<Csr>);

fn smp_fwd<T: Elem>(csr: &Csr, ss: [(&CpuStorage, &Layout); 3], h: usize) -> candle_core::Result<CpuStorage> {
    let q = data::<T>(ss[0].0, ss[0].1, "segment-max-plus")?;
    let b = data::<T>(ss[1].0, ss[1].1, "segment-max-plus")?;
    let a = data::<T>(ss[2].0, ss[2].1, "segment-max-plus")?;
    let mut out = vec![T::ZERO; csr.n * h];
    out.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        let seg = csr.seg(i);
        if seg.is_empty() {
            return;
        }
        let mut first = true;
        for e in seg {
            let j = csr.src[e] as usize;
            let (qe, bj) = (&q[e * h..(e + 1) * h], &b[j * h..(j + 1) * h]);
            if first {
                for c in 0..h {
                    row[c] = qe[c] + bj[c];
                }
                first = false;
            } else {
                for c in 0..h {
                    let v = qe[c] + bj[c];
                    row[c] = if v > row[c] { v } else { row[c] };
                }
            }
        }
        for (o, &av) in row.iter_mut().zip(&a[i * h..(i + 1) * h]) {
            *o += av;
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp3 for SegMaxPlus {
    fn name(&self) -> &'static str {
        "segment-max-plus"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "q")?;
        let (nb, hb) = dims2(l2, self.name(), "b")?;
        let (na, ha) = dims2(l3, self.name(), "a")?;
        if e != self.0.n_edges() || nb != self.0.n || na != self.0.n || hb != h || ha != h {
            bail!(
                "segment-max-plus: q {e}×{h}, b {nb}×{hb}, a {na}×{ha} do not fit a graph of {} vertices, {} edges",
                self.0.n,
                self.0.n_edges()
            );
        }
        let out = dispatch!(self.name(), s1, smp_fwd(&self.0, [(s1, l1), (s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((self.0.n, h))))
    }
    fn bwd(
        &self,
        q: &Tensor,
        b: &Tensor,
        _a: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (e, n) = (self.0.n_edges(), self.0.n);
        let packed = q.apply_op3_no_bwd(b, &grad.contiguous()?, &SegMaxPlusBwd(self.0.clone()))?;
        Ok((Some(packed.narrow(0, 0, e)?), Some(packed.narrow(0, e, n)?), Some(packed.narrow(0, e + n, n)?)))
    }
}

struct SegMaxPlusBwd(Arc<Csr>);

fn smp_bwd<T: Elem>(csr: &Csr, ss: [(&CpuStorage, &Layout); 3], h: usize) -> candle_core::Result<CpuStorage> {
    let q = data::<T>(ss[0].0, ss[0].1, "segment-max-plus-bwd")?;
    let b = data::<T>(ss[1].0, ss[1].1, "segment-max-plus-bwd")?;
    let g = data::<T>(ss[2].0, ss[2].1, "segment-max-plus-bwd")?;
    let (e, n) = (csr.n_edges(), csr.n);
    // The same sums and the same strict comparison as the forward, so the argmax is the forward's.
    let arg = argmax_rows::<T>(csr, h, |e, c| q[e * h + c] + b[csr.src[e] as usize * h + c]);
    let mut out = vec![T::ZERO; (e + 2 * n) * h];
    let (gq, rest) = out.split_at_mut(e * h);
    let (gb, ga) = rest.split_at_mut(n * h);
    gq.par_chunks_mut(h).enumerate().for_each(|(e, row)| {
        let i = csr.dst[e] as usize;
        for c in 0..h {
            if arg[i * h + c] == e as u32 {
                row[c] = g[i * h + c];
            }
        }
    });
    let gq: &[T] = gq;
    gb.par_chunks_mut(h).enumerate().for_each(|(v, row)| {
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let e = csr.src_edges[k] as usize;
            for (o, &gv) in row.iter_mut().zip(&gq[e * h..(e + 1) * h]) {
                *o += gv;
            }
        }
    });
    ga.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        if !csr.seg(i).is_empty() {
            row.copy_from_slice(&g[i * h..(i + 1) * h]);
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp3 for SegMaxPlusBwd {
    fn name(&self) -> &'static str {
        "segment-max-plus-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "q")?;
        let out = dispatch!(self.name(), s1, smp_bwd(&self.0, [(s1, l1), (s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((e + 2 * self.0.n, h))))
    }
}

// ---------------------------------------------------------------------------------------------
// add_bias

/// `x + 1 bᵀ`. `x`: [N, H], `b`: [H]. Its backward sums the gradient over rows in one row-major
/// pass (candle's broadcast backward reduces over dim 0, which is slow on tall matrices).
pub fn add_bias(x: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    if !x.device().is_cpu() {
        return x.broadcast_add(b);
    }
    x.contiguous()?.apply_op2(&b.contiguous()?, AddBias)
}

struct AddBias;

fn ab_fwd<T: Elem>(
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s1, l1, "add-bias")?;
    let b = data::<T>(s2, l2, "add-bias")?;
    // Written from x in parallel: a `to_vec` copy first would be one more single-threaded pass.
    let out = filled(x.len(), h * 64, |k, rows| {
        for (row, xr) in rows.chunks_mut(h).zip(x[k * h * 64..].chunks(h)) {
            for ((o, &xv), &bv) in row.iter_mut().zip(xr).zip(b) {
                o.write(xv + bv);
            }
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
        let (n, h) = dims2(l1, self.name(), "x")?;
        if l2.shape().dims() != [h] {
            bail!("add-bias: bias {:?} for rows of {h}", l2.shape().dims());
        }
        let out = dispatch!(self.name(), s1, ab_fwd(s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((n, h))))
    }
    fn bwd(
        &self,
        _x: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let gb = grad.contiguous()?.apply_op1_no_bwd(&ColumnSum)?;
        Ok((Some(grad.clone()), Some(gb)))
    }
}

struct ColumnSum;

fn cs_fwd<T: Elem>(s: &CpuStorage, l: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
    let g = data::<T>(s, l, "column-sum")?;
    let parts: Vec<Vec<T>> = g
        .par_chunks(h * 256)
        .map(|rows| {
            let mut acc = vec![T::ZERO; h];
            for row in rows.chunks(h) {
                for (a, &v) in acc.iter_mut().zip(row) {
                    *a += v;
                }
            }
            acc
        })
        .collect();
    let mut out = vec![T::ZERO; h];
    for p in parts {
        for (o, v) in out.iter_mut().zip(p) {
            *o += v;
        }
    }
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for ColumnSum {
    fn name(&self) -> &'static str {
        "column-sum"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (_, h) = dims2(l, self.name(), "x")?;
        let out = dispatch!(self.name(), s, cs_fwd(s, l, h))?;
        Ok((out, Shape::from(h)))
    }
}

// ---------------------------------------------------------------------------------------------
// segment_max_linear

/// out_i = A_i + max_{e→i} ((Hd W₁ᵀ)_e + B_src(e)) channel-wise (0 for a target without edges):
/// the last linear map of the EdgeConv messages fused with the max. `hd`: [E, K], `w1`: [H, K],
/// `b`, `a`: [n, H]; returns [n, H].
///
/// The product runs as one candle GEMM outside the autograd graph; the backward exploits that
/// only one edge per (target, channel) receives gradient, so ∂/∂Hd and ∂/∂W₁ cost n·H·K
/// multiply-adds instead of two dense E·H·K GEMMs.
pub fn segment_max_linear(
    hd: &Tensor,
    w1: &Tensor,
    b: &Tensor,
    a: &Tensor,
    csr: &Arc<Csr>,
) -> candle_core::Result<Tensor> {
    let q = hd.detach().matmul(&w1.detach().t()?)?;
    let wba = Tensor::cat(&[w1, b, a], 0)?;
    hd.contiguous()?.apply_op3(&q, &wba, SegMaxLinear(csr.clone()))
}

struct SegMaxLinear(Arc<Csr>);

fn sml_fwd<T: Elem>(csr: &Csr, ss: [(&CpuStorage, &Layout); 2], h: usize) -> candle_core::Result<CpuStorage> {
    let q = data::<T>(ss[0].0, ss[0].1, "segment-max-linear")?;
    let wba = data::<T>(ss[1].0, ss[1].1, "segment-max-linear")?;
    let n = csr.n;
    let bb = &wba[h * h..(h + n) * h];
    let aa = &wba[(h + n) * h..(h + 2 * n) * h];
    let mut out = vec![T::ZERO; n * h];
    out.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        let seg = csr.seg(i);
        if seg.is_empty() {
            return;
        }
        let mut first = true;
        for e in seg {
            let j = csr.src[e] as usize;
            let (qe, bj) = (&q[e * h..(e + 1) * h], &bb[j * h..(j + 1) * h]);
            if first {
                for c in 0..h {
                    row[c] = qe[c] + bj[c];
                }
                first = false;
            } else {
                for c in 0..h {
                    let v = qe[c] + bj[c];
                    row[c] = if v > row[c] { v } else { row[c] };
                }
            }
        }
        for (o, &av) in row.iter_mut().zip(&aa[i * h..(i + 1) * h]) {
            *o += av;
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp3 for SegMaxLinear {
    fn name(&self) -> &'static str {
        "segment-max-linear"
    }
    fn cpu_fwd(
        &self,
        _s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, _k) = dims2(l1, self.name(), "hd")?;
        let (eq, h) = dims2(l2, self.name(), "q")?;
        let (rows, hw) = dims2(l3, self.name(), "[w1; b; a]")?;
        let n = self.0.n;
        if e != self.0.n_edges() || eq != e || hw != h || rows != h + 2 * n {
            bail!("segment-max-linear: hd {e} rows, q {eq}×{h}, [w1; b; a] {rows}×{hw} do not fit a graph of {n} vertices, {} edges with H = {h}", self.0.n_edges());
        }
        let out = dispatch!(self.name(), s2, sml_fwd(&self.0, [(s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((n, h))))
    }
    fn bwd(
        &self,
        hd: &Tensor,
        q: &Tensor,
        wba: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let e = self.0.n_edges();
        // grad [n, H] and hd [E, K] travel in one packed input: rows [0, E) hd, then grad
        // (only when K = H, which holds for every EdgeConv here; otherwise pad).
        let k = hd.dim(1)?;
        let h = grad.dim(1)?;
        if k != h {
            candle_core::bail!("segment-max-linear backward needs K = H, got K = {k}, H = {h}");
        }
        let hg = Tensor::cat(&[hd, &grad.contiguous()?], 0)?;
        let packed = hg.apply_op3_no_bwd(q, wba, &SegMaxLinearBwd(self.0.clone()))?;
        let n = self.0.n;
        Ok((Some(packed.narrow(0, 0, e)?), None, Some(packed.narrow(0, e, h + 2 * n)?)))
    }
}

struct SegMaxLinearBwd(Arc<Csr>);

fn sml_bwd<T: Elem>(csr: &Csr, ss: [(&CpuStorage, &Layout); 3], h: usize) -> candle_core::Result<CpuStorage> {
    let hg = data::<T>(ss[0].0, ss[0].1, "segment-max-linear-bwd")?;
    let q = data::<T>(ss[1].0, ss[1].1, "segment-max-linear-bwd")?;
    let wba = data::<T>(ss[2].0, ss[2].1, "segment-max-linear-bwd")?;
    let (e, n) = (csr.n_edges(), csr.n);
    let (hd, g) = hg.split_at(e * h);
    Ok(T::to_cpu_storage_owned(sml_bwd_core(csr, hd, g, q, &wba[..h * h], &wba[h * h..(h + n) * h], h)))
}

/// Backward of out_i = A_i + max_e((Hd W₁ᵀ)_e + B_src): packed [∂Hd (E rows); ∂W₁ (H); ∂B (n); ∂A (n)].
fn sml_bwd_core<T: Elem>(csr: &Csr, hd: &[T], g: &[T], q: &[T], w1: &[T], bb: &[T], h: usize) -> Vec<T> {
    let (e, n) = (csr.n_edges(), csr.n);
    // The same sums and the same strict comparison as the forward, so the argmax is the forward's.
    let arg = argmax_rows::<T>(csr, h, |e, c| q[e * h + c] + bb[csr.src[e] as usize * h + c]);
    let mut out = vec![T::ZERO; (e + h + 2 * n) * h];
    let (ghd, rest) = out.split_at_mut(e * h);
    let (gw1, rest) = rest.split_at_mut(h * h);
    let (gb, ga) = rest.split_at_mut(n * h);
    // ∂/∂Hd_e = Σ_{c: argmax(dst e, c) = e} g[dst e, c] · W₁[c, :]
    ghd.par_chunks_mut(h).enumerate().for_each(|(e, row)| {
        let i = csr.dst[e] as usize;
        for c in 0..h {
            if arg[i * h + c] == e as u32 {
                let gv = g[i * h + c];
                for (o, &w) in row.iter_mut().zip(&w1[c * h..(c + 1) * h]) {
                    *o += gv * w;
                }
            }
        }
    });
    // ∂/∂W₁[c, :] = Σ_i g[i, c] · Hd[argmax(i, c), :], accumulated target by target (each
    // target's Hd rows are adjacent in CSR order, so they stay in cache) into one [H, H] partial
    // per fixed block of targets, then the partials summed in block order (deterministic for
    // any thread count).
    const BLOCKS: usize = 8;
    let per = n.div_ceil(BLOCKS).max(1);
    let partials: Vec<Vec<T>> = (0..n.div_ceil(per))
        .into_par_iter()
        .map(|blk| {
            let mut acc = vec![T::ZERO; h * h];
            for i in blk * per..((blk + 1) * per).min(n) {
                for c in 0..h {
                    let ei = arg[i * h + c];
                    if ei != u32::MAX {
                        let gv = g[i * h + c];
                        let he = &hd[ei as usize * h..(ei as usize + 1) * h];
                        for (o, &x) in acc[c * h..(c + 1) * h].iter_mut().zip(he) {
                            *o += gv * x;
                        }
                    }
                }
            }
            acc
        })
        .collect();
    for p in &partials {
        for (o, &v) in gw1.iter_mut().zip(p) {
            *o += v;
        }
    }
    // ∂/∂B_v = Σ over (i, c) whose argmax edge has source v; by source, without conflicts.
    gb.par_chunks_mut(h).enumerate().for_each(|(v, row)| {
        for kk in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let ed = csr.src_edges[kk] as usize;
            let i = csr.dst[ed] as usize;
            for c in 0..h {
                row[c] += if arg[i * h + c] == ed as u32 { g[i * h + c] } else { T::ZERO };
            }
        }
    });
    ga.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        if !csr.seg(i).is_empty() {
            row.copy_from_slice(&g[i * h..(i + 1) * h]);
        }
    });
    out
}

/// Backward of [`edge_hidden`] from its result and output gradient: packed [∂P; ∂u] and the
/// number of rows of ∂P.
pub(crate) fn edge_hidden_bwd(
    res: &Tensor,
    grad: &Tensor,
    csr: &Arc<Csr>,
    frames: usize,
) -> candle_core::Result<(Tensor, usize)> {
    let ep = csr.n_edges() / frames;
    Ok((res.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &EdgeHiddenBwd { csr: csr.clone(), frames })?, ep))
}

/// Backward of [`gather_diff_relu`] from its result D [E, C] and ∂D: ∂x [n, C].
pub(crate) fn gather_diff_relu_bwd(d: &Tensor, grad: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    d.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &GatherDiffReluBwd(csr.clone()))
}

/// Σ over rows: [N, H] → [H], one row-major pass (no autograd).
pub(crate) fn column_sum(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1_no_bwd(&ColumnSum)
}

impl CustomOp3 for SegMaxLinearBwd {
    fn name(&self) -> &'static str {
        "segment-max-linear-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (_, h) = dims2(l2, self.name(), "q")?;
        let out = dispatch!(self.name(), s1, sml_bwd(&self.0, [(s1, l1), (s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((self.0.n_edges() + h + 2 * self.0.n, h))))
    }
}

// ---------------------------------------------------------------------------------------------
// add_masked (backward helper)

/// `acc + v ∘ 1[m > 0]` element-wise (no autograd); all [N, C]. The ReLU backward of a per-vertex
/// product folded into the accumulation of an input gradient.
pub(crate) fn add_masked(acc: &Tensor, v: &Tensor, m: &Tensor) -> candle_core::Result<Tensor> {
    acc.contiguous()?.apply_op3_no_bwd(&v.contiguous()?, &m.contiguous()?, &AddMasked)
}

struct AddMasked;

fn am_fwd<T: Elem>(ss: [(&CpuStorage, &Layout); 3]) -> candle_core::Result<CpuStorage> {
    let acc = data::<T>(ss[0].0, ss[0].1, "add-masked")?;
    let v = data::<T>(ss[1].0, ss[1].1, "add-masked")?;
    let m = data::<T>(ss[2].0, ss[2].1, "add-masked")?;
    let out: Vec<T> = acc
        .par_iter()
        .zip(v)
        .zip(m)
        .with_min_len(4096)
        .map(|((&a, &vv), &mv)| a + if mv > T::ZERO { vv } else { T::ZERO })
        .collect();
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp3 for AddMasked {
    fn name(&self) -> &'static str {
        "add-masked"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let (r, c) = dims2(l1, self.name(), "acc")?;
        if dims2(l2, self.name(), "v")? != (r, c) || dims2(l3, self.name(), "m")? != (r, c) {
            bail!("add-masked: v {:?}, m {:?} for acc {r}×{c}", l2.shape().dims(), l3.shape().dims());
        }
        let out = dispatch!(self.name(), s1, am_fwd([(s1, l1), (s2, l2), (s3, l3)]))?;
        Ok((out, Shape::from((r, c))))
    }
}

// ---------------------------------------------------------------------------------------------
// parallel element-wise helpers (no autograd)

/// Elements per parallel work item of the element-wise helpers (256 KB of f32).
const ELEMS: usize = 1 << 16;

/// A vector of `len` values all of which `fill` writes before anyone reads them: skips the zero
/// pass (and the page clearing behind it) of `vec![0; len]` on these tens-of-MB buffers.
/// `fill(k, chunk)` gets the k-th run of `chunk` slots (the last one may be shorter).
pub(crate) fn filled<T: Copy + Send, F: Fn(usize, &mut [std::mem::MaybeUninit<T>]) + Sync>(
    len: usize,
    chunk: usize,
    fill: F,
) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(len);
    v.spare_capacity_mut()[..len].par_chunks_mut(chunk).enumerate().for_each(|(k, c)| fill(k, c));
    // SAFETY: every chunk of the first `len` slots was written by `fill` (callers write each
    // element of their chunk), and T: Copy has no drop glue.
    unsafe { v.set_len(len) };
    v
}

/// A copy of `src` made on all rayon threads (candle's copies run on the calling thread alone).
pub(crate) fn par_copy<T: Copy + Send + Sync>(src: &[T]) -> Vec<T> {
    filled(src.len(), ELEMS, |k, o| {
        for (o, &v) in o.iter_mut().zip(&src[k * ELEMS..]) {
            o.write(v);
        }
    })
}

/// relu(x) with its backward g ∘ 1[x > 0] (PyTorch's: 0 at x = 0), both in parallel. candle's
/// relu runs on the calling thread, and its backward is five passes there (zeros, comparison,
/// cast, product, gradient sum). Other devices fall back to candle's relu.
pub fn relu_parallel(x: &Tensor) -> candle_core::Result<Tensor> {
    if !x.device().is_cpu() {
        return x.relu();
    }
    x.contiguous()?.apply_op1(Relu)
}

struct Relu;

impl CustomOp1 for Relu {
    fn name(&self) -> &'static str {
        "relu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let out = dispatch!(self.name(), s, relu_fwd(s, l))?;
        Ok((out, l.shape().clone()))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(grad.contiguous()?.apply_op2_no_bwd(&arg.contiguous()?, &ReluGrad)?))
    }
}

/// g ∘ 1[x > 0] for [`Relu`]'s backward.
struct ReluGrad;

fn relu_grad_fwd<T: Elem>(
    sg: &CpuStorage,
    lg: &Layout,
    sx: &CpuStorage,
    lx: &Layout,
) -> candle_core::Result<CpuStorage> {
    let (g, x) = (data::<T>(sg, lg, "relu-grad")?, data::<T>(sx, lx, "relu-grad")?);
    if g.len() != x.len() {
        bail!("relu-grad: gradient of {} values for an input of {}", g.len(), x.len());
    }
    let out = filled(g.len(), ELEMS, |k, o| {
        for ((o, &gv), &xv) in o.iter_mut().zip(&g[k * ELEMS..]).zip(&x[k * ELEMS..]) {
            o.write(if xv > T::ZERO { gv } else { T::ZERO });
        }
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
        let out = dispatch!(self.name(), sg, relu_grad_fwd(sg, lg, sx, lx))?;
        Ok((out, lg.shape().clone()))
    }
}

/// relu(x), detached and computed in parallel (the EdgeConv's saved relu(x)): [`relu_parallel`]
/// on a detached input, which records no graph node.
pub(crate) fn relu_detached(x: &Tensor) -> candle_core::Result<Tensor> {
    relu_parallel(&x.detach())
}

fn relu_fwd<T: Elem>(s: &CpuStorage, l: &Layout) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s, l, "relu")?;
    let out = filled(x.len(), ELEMS, |k, o| {
        for (o, &v) in o.iter_mut().zip(&x[k * ELEMS..]) {
            o.write(relu(v));
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

/// `acc += v` in place and in parallel, both contiguous with the same shape. For gradient sums
/// that the backward owns alone (a fresh `acc` no other tensor shares).
pub(crate) fn add_assign(acc: &Tensor, v: &Tensor) -> candle_core::Result<()> {
    if acc.dims() != v.dims() || acc.dtype() != v.dtype() {
        bail!("add-assign: {:?} {:?} += {:?} {:?}", acc.dims(), acc.dtype(), v.dims(), v.dtype());
    }
    acc.inplace_op2(&v.contiguous()?, &AddAssign)
}

struct AddAssign;

fn add_assign_fwd<T: Elem>(d: &mut CpuStorage, dl: &Layout, s: &CpuStorage, sl: &Layout) -> candle_core::Result<()> {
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
        dispatch!(self.name(), s, add_assign_fwd(d, dl, s, sl))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    /// Sizes around the work-item length, so that the last item is partial.
    const LENS: [usize; 3] = [7, super::ELEMS, 3 * super::ELEMS + 5];

    #[test]
    fn parallel_relu_and_its_gradient_equal_pytorchs_rule() {
        let dev = Device::Cpu;
        for len in LENS {
            let mut xs: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
            xs[len / 2] = 0.0; // PyTorch's relu passes no gradient at 0 (candle's passes 1).
            let x = candle_core::Var::from_vec(xs.clone(), len, &dev).unwrap();
            let w: Vec<f64> = Tensor::randn(0f64, 1.0, len, &dev).unwrap().to_vec1().unwrap();
            let y = super::relu_parallel(&x).unwrap();
            let ys: Vec<f64> = y.to_vec1().unwrap();
            let g = (y * Tensor::new(w.as_slice(), &dev).unwrap()).unwrap().sum_all().unwrap().backward().unwrap();
            let gs: Vec<f64> = g.get(&x).unwrap().to_vec1().unwrap();
            for k in 0..len {
                assert_eq!(ys[k], xs[k].max(0.0));
                assert_eq!(gs[k], if xs[k] > 0.0 { w[k] } else { 0.0 }, "at {k}, x = {}", xs[k]);
            }
        }
    }

    #[test]
    fn parallel_helpers_equal_their_serial_definitions() {
        let dev = Device::Cpu;
        for len in LENS {
            let x = Tensor::randn(0f64, 1.0, (len, 1), &dev).unwrap();
            let v = Tensor::randn(0f32, 1.0, (len, 1), &dev).unwrap();
            let xs: Vec<f64> = x.flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(super::par_copy(&xs), xs);
            let r: Vec<f64> = super::relu_detached(&x).unwrap().flatten_all().unwrap().to_vec1().unwrap();
            assert_eq!(r, xs.iter().map(|&a| a.max(0.0)).collect::<Vec<_>>());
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
