//! H_e = relu(P_{e mod E_P} + u_dst(e)) for every edge, one pass (P shared by the T frames of a
//! replicated graph when E_P = E/T); backward: the ReLU mask, a segment sum for ∂u and a frame sum
//! for ∂P.

use std::sync::Arc;

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::model::graph::Csr;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::{relu, Elem};

/// relu(P_{e mod E_P} + u_dst(e)) for every edge of `csr` (the T-fold replicated graph when
/// `frames` = T > 1: a time-invariant P of E_P = E/T rows is shared by all frames).
/// `p`: [E_P, H]; `u`: [n, H]; returns [E, H].
pub fn edge_hidden(p: &Tensor, u: &Tensor, csr: &Arc<Csr>, frames: usize) -> candle_core::Result<Tensor> {
    p.contiguous()?.apply_op2(&u.contiguous()?, EdgeHidden { csr: csr.clone(), frames })
}

/// Backward of [`edge_hidden`] from its result and output gradient: packed [∂P; ∂u] and the
/// number of rows of ∂P (no autograd).
pub fn edge_hidden_bwd(
    res: &Tensor,
    grad: &Tensor,
    csr: &Arc<Csr>,
    frames: usize,
) -> candle_core::Result<(Tensor, usize)> {
    let ep = csr.n_edges() / frames;
    Ok((res.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &EdgeHiddenBwd { csr: csr.clone(), frames })?, ep))
}

struct EdgeHidden {
    csr: Arc<Csr>,
    frames: usize,
}

fn forward<T: Elem>(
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
        crate::model::kernels::portable::cpu_kernel(self.name())?;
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
        let out = dispatch!(self.name(), s1, forward(&self.csr, ep, s1, l1, s2, l2, h))?;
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

fn backward<T: Elem>(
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
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (e, h) = dims2(l1, self.name(), "res")?;
        let out = dispatch!(self.name(), s1, backward(&self.csr, self.frames, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e / self.frames + self.csr.n, h))))
    }
}
