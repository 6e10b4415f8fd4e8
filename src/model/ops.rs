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
//!
//! Ties in a max send the whole gradient to the first maximal edge in CSR order (as PyG with
//! torch_scatter does); the graph is deduplicated, so ties are between distinct messages only.
//! All inputs must be contiguous (the wrappers make them so). On CUDA/Metal the ops return
//! candle's "no cuda implementation" error.

use std::sync::Arc;

use candle_core::{bail, backend::BackendStorage, CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Shape, Tensor, WithDType};
use rayon::prelude::*;

use super::graph::Csr;

/// Scalar types the kernels run in.
pub trait Elem: WithDType + PartialOrd + std::ops::AddAssign + std::ops::SubAssign + Send + Sync {
    const ZERO: Self;
}
impl Elem for f32 {
    const ZERO: Self = 0.0;
}
impl Elem for f64 {
    const ZERO: Self = 0.0;
}

fn data<'a, T: WithDType>(s: &'a CpuStorage, l: &Layout, op: &str) -> candle_core::Result<&'a [T]> {
    let d = s.as_slice::<T>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&d[a..b]),
        None => bail!("{op}: input must be contiguous"),
    }
}

fn dims2(l: &Layout, op: &str, what: &str) -> candle_core::Result<(usize, usize)> {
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
                if v > best[c] {
                    best[c] = v;
                    row[c] = e as u32;
                }
            }
        }
    });
    arg
}

// ---------------------------------------------------------------------------------------------
// segment_max

/// Channel-wise max of edge messages over each target's incoming edges.
/// `messages`: [E, H] in CSR edge order of `csr`; returns [n, H]; a target without edges gets 0.
pub fn segment_max(messages: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    messages.contiguous()?.apply_op1(SegmentMax(csr.clone()))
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
                if v > *o {
                    *o = v;
                }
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

fn segment_max_bwd<T: Elem>(csr: &Csr, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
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
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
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

fn gdr_bwd<T: Elem>(csr: &Csr, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, c: usize) -> candle_core::Result<CpuStorage> {
    let d = data::<T>(s1, l1, "gather-diff-relu-bwd")?;
    let g = data::<T>(s2, l2, "gather-diff-relu-bwd")?;
    let mut out = vec![T::ZERO; csr.n * c];
    out.par_chunks_mut(c).enumerate().for_each(|(v, row)| {
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let e = csr.src_edges[k] as usize;
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                if dv > T::ZERO {
                    *o += gv;
                }
            }
        }
        for e in csr.seg(v) {
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                if dv > T::ZERO {
                    *o -= gv;
                }
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for GatherDiffReluBwd {
    fn name(&self) -> &'static str {
        "gather-diff-relu-bwd"
    }
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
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

fn eh_fwd<T: Elem>(csr: &Csr, ep: usize, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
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
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (ep, h) = dims2(l1, self.name(), "p")?;
        let (n, h2) = dims2(l2, self.name(), "u")?;
        let e = self.csr.n_edges();
        if h != h2 || n != self.csr.n || ep * self.frames != e {
            bail!("edge-hidden: p {ep}×{h}, u {n}×{h2} do not fit a graph of {} vertices, {e} edges, {} frames", self.csr.n, self.frames);
        }
        let out = dispatch!(self.name(), s1, eh_fwd(&self.csr, ep, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e, h))))
    }
    fn bwd(&self, arg1: &Tensor, _arg2: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let ep = arg1.dim(0)?;
        let packed = res.apply_op2_no_bwd(&grad.contiguous()?, &EdgeHiddenBwd { csr: self.csr.clone(), frames: self.frames })?;
        Ok((Some(packed.narrow(0, 0, ep)?), Some(packed.narrow(0, ep, self.csr.n)?)))
    }
}

struct EdgeHiddenBwd {
    csr: Arc<Csr>,
    frames: usize,
}

fn eh_bwd<T: Elem>(csr: &Csr, frames: usize, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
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
                if rv > T::ZERO {
                    *o += gv;
                }
            }
        }
    });
    gu.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
        for e in csr.seg(i) {
            for (o, (&rv, &gv)) in row.iter_mut().zip(r[e * h..(e + 1) * h].iter().zip(&g[e * h..(e + 1) * h])) {
                if rv > T::ZERO {
                    *o += gv;
                }
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for EdgeHiddenBwd {
    fn name(&self) -> &'static str {
        "edge-hidden-bwd"
    }
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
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
                    if v > row[c] {
                        row[c] = v;
                    }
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
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "q")?;
        let (nb, hb) = dims2(l2, self.name(), "b")?;
        let (na, ha) = dims2(l3, self.name(), "a")?;
        if e != self.0.n_edges() || nb != self.0.n || na != self.0.n || hb != h || ha != h {
            bail!("segment-max-plus: q {e}×{h}, b {nb}×{hb}, a {na}×{ha} do not fit a graph of {} vertices, {} edges", self.0.n, self.0.n_edges());
        }
        let out = dispatch!(self.name(), s1, smp_fwd(&self.0, [(s1, l1), (s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((self.0.n, h))))
    }
    fn bwd(&self, q: &Tensor, b: &Tensor, _a: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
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
    fn cpu_fwd(&self, s1: &CpuStorage, l1: &Layout, s2: &CpuStorage, l2: &Layout, s3: &CpuStorage, l3: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let (e, h) = dims2(l1, self.name(), "q")?;
        let out = dispatch!(self.name(), s1, smp_bwd(&self.0, [(s1, l1), (s2, l2), (s3, l3)], h))?;
        Ok((out, Shape::from((e + 2 * self.0.n, h))))
    }
}
