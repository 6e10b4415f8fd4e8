//! The segment max of the EdgeConvs, one loop for every formula: out_i = A_i + max_{e→i} M_e
//! channel-wise over target i's incoming edges, with the first maximal edge per (target,
//! channel) kept (strictly greater replaces: the first maximal edge in CSR order gets the
//! gradient, as PyG with torch_scatter does). M_e is a message row ([`segment_max_row`]'s `msg`):
//! the plain messages of the reference EdgeConv, or Q_e + B_src(e) in the fused one.
//!
//! The fused EdgeConv keeps the argmax from the forward ([`segment_max_plus_arg`]), so that the
//! backward neither keeps Q and B alive nor repeats the E·H comparisons. Its backward scatters
//! the output gradient to a dense ∂Q [E, H] (zero off the argmax), which turns ∂Hd = ∂Q W₁ and
//! ∂W₁ = ∂Qᵀ Hd into two GEMMs instead of sparse loops: more multiply-adds, but at the GEMM rate
//! (benches/README.md). Outside autograd: the fused op's node owns these values.

use std::ops::Range;
use std::sync::Arc;

use candle_core::{bail, DType, Tensor};
use rayon::prelude::*;

use super::fill::filled;
use super::storage::with_slices;
use super::Elem;
use crate::model::graph::Csr;

/// Argmax edge per (target, channel), row-major [n, H]; `u32::MAX` for a target without edges.
pub(crate) type Argmax = Arc<Vec<u32>>;

/// `row` = max over the edges `seg` of the message rows `msg(e)`, channel-wise, then + `add`,
/// and `arg` = the first maximal edge per channel. A target without edges leaves `row` and `arg`
/// as they are (callers start them at 0 and `u32::MAX`).
#[inline(always)]
pub(crate) fn segment_max_row<T: Elem, I: Iterator<Item = T>>(
    seg: Range<usize>,
    row: &mut [T],
    arg: &mut [u32],
    msg: impl Fn(usize) -> I,
    add: Option<&[T]>,
) {
    if seg.is_empty() {
        return;
    }
    for ((o, a), v) in row.iter_mut().zip(arg.iter_mut()).zip(msg(seg.start)) {
        *o = v;
        *a = seg.start as u32;
    }
    for e in seg.start + 1..seg.end {
        for ((o, a), v) in row.iter_mut().zip(arg.iter_mut()).zip(msg(e)) {
            // Branch-free selects: the comparisons are data-dependent coin flips.
            let gt = v > *o;
            *o = if gt { v } else { *o };
            *a = if gt { e as u32 } else { *a };
        }
    }
    if let Some(add) = add {
        for (o, &av) in row.iter_mut().zip(add) {
            *o += av;
        }
    }
}

/// [`segment_max_row`] for every target of `csr`, H channels, with `add(i)` the row added to
/// target i's max: ([n, H], argmax); 0 and `u32::MAX` for targets without edges.
pub(crate) fn segment_max_rows<T: Elem, I: Iterator<Item = T>>(
    csr: &Csr,
    h: usize,
    msg: impl Fn(usize) -> I + Sync,
    add: Option<&[T]>,
) -> (Vec<T>, Vec<u32>) {
    let mut arg = vec![u32::MAX; csr.n * h];
    let mut out = vec![T::ZERO; csr.n * h];
    out.par_chunks_mut(h).zip(arg.par_chunks_mut(h)).enumerate().for_each(|(i, (row, ar))| {
        segment_max_row(csr.seg(i), row, ar, &msg, add.map(|a| &a[i * h..(i + 1) * h]));
    });
    (out, arg)
}

/// out_i = A_i + max_{e→i}(Q_e + B_src(e)) (0 for a target without edges) and its argmax.
/// `q`: [E, H]; `b`, `a`: [n, H]; returns ([n, H], argmax). CPU, f32 or f64; no autograd.
pub fn segment_max_plus_arg(
    q: &Tensor,
    b: &Tensor,
    a: &Tensor,
    csr: &Arc<Csr>,
) -> candle_core::Result<(Tensor, Argmax)> {
    let (e, h) = q.dims2()?;
    if e != csr.n_edges() || b.dims2()? != (csr.n, h) || a.dims2()? != (csr.n, h) {
        bail!(
            "segment-max-plus-arg: q {:?}, b {:?}, a {:?} do not fit a graph of {} vertices, {} edges",
            q.dims(),
            b.dims(),
            a.dims(),
            csr.n,
            csr.n_edges()
        );
    }
    fn go<T: Elem>(q: &Tensor, b: &Tensor, a: &Tensor, csr: &Csr, h: usize) -> candle_core::Result<(Tensor, Vec<u32>)> {
        let (out, arg) = with_slices::<T, 3, _>([q, b, a], "segment-max-plus-arg", |[q, b, a]| {
            let msg = move |e: usize| {
                let j = csr.src[e] as usize;
                q[e * h..(e + 1) * h].iter().zip(&b[j * h..(j + 1) * h]).map(|(&qv, &bv)| qv + bv)
            };
            segment_max_rows(csr, h, msg, Some(a))
        })?;
        Ok((Tensor::from_vec(out, (csr.n, h), q.device())?, arg))
    }
    let (out, arg) = match q.dtype() {
        DType::F32 => go::<f32>(q, b, a, csr, h)?,
        DType::F64 => go::<f64>(q, b, a, csr, h)?,
        d => bail!("segment-max-plus-arg: unsupported dtype {d:?} (f32 or f64)"),
    };
    Ok((out, Arc::new(arg)))
}

/// (n, H) of an output gradient that fits `arg` and `csr`.
fn bwd_dims(g: &Tensor, arg: &Argmax, csr: &Csr) -> candle_core::Result<(usize, usize)> {
    let (n, h) = g.dims2()?;
    if n != csr.n || arg.len() != n * h {
        bail!(
            "segment-max-plus-arg-bwd: gradient {:?} and argmax of {} entries do not fit a graph of {} vertices",
            g.dims(),
            arg.len(),
            csr.n
        );
    }
    Ok((n, h))
}

/// ∂M [E, H] of a segment max from its output gradient `g` [n, H] and argmax: ∂M_e[c] =
/// g[dst e, c] where e is the argmax, else 0.
pub(crate) fn scatter_to_argmax<T: Elem>(g: &[T], arg: &[u32], csr: &Csr, h: usize) -> Vec<T> {
    filled::<T, _>(csr.n_edges() * h, h, |span, out| {
        let e = span.start / h;
        let i = csr.dst[e] as usize;
        let (ar, gr) = (&arg[i * h..(i + 1) * h], &g[i * h..(i + 1) * h]);
        out.extend(ar.iter().zip(gr).map(|(&a, &gv)| if a == e as u32 { gv } else { T::ZERO }));
    })
}

/// Backward of [`segment_max_plus_arg`] for the output gradient `g` [n, H]: ∂Q [E, H] (zero off
/// the argmax) and [∂A | ∂B] [n, 2H], side by side because both meet the same input x next.
pub fn segment_max_plus_arg_bwd(g: &Tensor, arg: &Argmax, csr: &Arc<Csr>) -> candle_core::Result<(Tensor, Tensor)> {
    let (n, h) = bwd_dims(g, arg, csr)?;
    let dev = g.device().clone();
    let e = csr.n_edges();
    macro_rules! run {
        ($t:ty) => {{
            let (gq, gab) = with_slices::<$t, 1, _>([g], "segment-max-plus-arg-bwd", |[g]| {
                (scatter_to_argmax(g, arg, csr, h), gab_from_arg(g, arg, csr, h))
            })?;
            Ok((Tensor::from_vec(gq, (e, h), &dev)?, Tensor::from_vec(gab, (n, 2 * h), &dev)?))
        }};
    }
    match g.dtype() {
        DType::F32 => run!(f32),
        DType::F64 => run!(f64),
        d => bail!("segment-max-plus-arg-bwd: unsupported dtype {d:?} (f32 or f64)"),
    }
}

/// [∂A | ∂B] [n, 2H] of [`segment_max_plus_arg`] from the output gradient and the argmax alone:
/// ∂A_v = g_v (0 for a vertex without incoming edges: A is not added there), ∂B_v = Σ over v's
/// outgoing edges e of g_{dst e} on the channels whose argmax is e.
fn gab_from_arg<T: Elem>(g: &[T], arg: &[u32], csr: &Csr, h: usize) -> Vec<T> {
    filled::<T, _>(csr.n * 2 * h, 2 * h, |span, out| {
        let v = span.start / (2 * h);
        let live = !csr.seg(v).is_empty();
        out.extend(g[v * h..(v + 1) * h].iter().map(|&gv| if live { gv } else { T::ZERO }));
        let mut acc = vec![T::ZERO; h];
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let ed = csr.src_edges[k] as usize;
            let i = csr.dst[ed] as usize;
            for ((o, &a), &gv) in acc.iter_mut().zip(&arg[i * h..(i + 1) * h]).zip(&g[i * h..(i + 1) * h]) {
                *o += if a == ed as u32 { gv } else { T::ZERO };
            }
        }
        out.extend(acc);
    })
}

/// Only the [∂A | ∂B] half of [`segment_max_plus_arg_bwd`] (the tiled backward builds ∂Q per tile).
pub fn segment_max_plus_arg_bwd_ab(g: &Tensor, arg: &Argmax, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    let (n, h) = bwd_dims(g, arg, csr)?;
    let op = "segment-max-plus-arg-bwd";
    match g.dtype() {
        DType::F32 => Tensor::from_vec(
            with_slices::<f32, 1, _>([g], op, |[g]| gab_from_arg(g, arg, csr, h))?,
            (n, 2 * h),
            g.device(),
        ),
        DType::F64 => Tensor::from_vec(
            with_slices::<f64, 1, _>([g], op, |[g]| gab_from_arg(g, arg, csr, h))?,
            (n, 2 * h),
            g.device(),
        ),
        d => bail!("{op}: unsupported dtype {d:?} (f32 or f64)"),
    }
}
