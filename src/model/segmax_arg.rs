//! The max of the fused EdgeConv with its argmax kept from the forward.
//!
//! out_i = A_i + max_{e→i}(Q_e + B_src(e)) channel-wise, and the first maximal edge per
//! (target, channel) saved, so that the backward neither keeps Q and B alive nor repeats the
//! E·H comparisons. The backward scatters the output gradient to a dense ∂Q [E, H] (zero off the
//! argmax), which turns ∂Hd = ∂Q W₁ and ∂W₁ = ∂Qᵀ Hd into two GEMMs instead of sparse loops
//! (6× the multiply-adds, but at the GEMM rate: ≈ 5× less time at T = 7, benches/README.md).
//! Outside autograd: the fused op's node owns these values.

use std::sync::Arc;

use candle_core::{bail, DType, Tensor};
use rayon::prelude::*;

use super::graph::Csr;
use super::ops::Elem;

/// Argmax edge per (target, channel), row-major [n, H]; `u32::MAX` for a target without edges.
pub(crate) type Argmax = Arc<Vec<u32>>;

/// Contiguous CPU data of `t` as `&[T]`.
fn with_slice<T: Elem, R>(t: &Tensor, f: impl FnOnce(&[T]) -> R) -> candle_core::Result<R> {
    let t = t.contiguous()?;
    let (g, l) = t.storage_and_layout();
    let (a, z) = l
        .contiguous_offsets()
        .ok_or_else(|| candle_core::Error::Msg("segmax-arg: not contiguous".into()))?;
    match &*g {
        candle_core::Storage::Cpu(s) => Ok(f(&s.as_slice::<T>()?[a..z])),
        _ => bail!("segmax-arg: CPU tensors only"),
    }
}

/// A vector of `len` values all of which `fill` writes before anyone reads them: skips the zero
/// pass (and the page clearing behind it) of `vec![0; len]` on these tens-of-MB buffers.
fn filled<T: Copy + Send, F: Fn(usize, &mut [std::mem::MaybeUninit<T>]) + Sync>(
    len: usize,
    chunk: usize,
    fill: F,
) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(len);
    v.spare_capacity_mut()[..len]
        .par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(k, c)| fill(k, c));
    // SAFETY: every chunk of the first `len` slots was written by `fill` (callers write each
    // element of their chunk), and T: Copy has no drop glue.
    unsafe { v.set_len(len) };
    v
}

fn smpa<T: Elem>(
    q: &[T],
    b: &[T],
    a: &[T],
    csr: &Csr,
    h: usize,
) -> (Vec<T>, Vec<u32>) {
    let n = csr.n;
    let mut arg = vec![u32::MAX; n * h];
    let mut out = vec![T::ZERO; n * h];
    out.par_chunks_mut(h)
        .zip(arg.par_chunks_mut(h))
        .enumerate()
        .for_each(|(i, (row, ar))| {
            let seg = csr.seg(i);
            if seg.is_empty() {
                return;
            }
            let j = csr.src[seg.start] as usize;
            let (qe, bj) = (&q[seg.start * h..(seg.start + 1) * h], &b[j * h..(j + 1) * h]);
            for (((o, a), &qv), &bv) in row.iter_mut().zip(ar.iter_mut()).zip(qe).zip(bj) {
                *o = qv + bv;
                *a = seg.start as u32;
            }
            for e in seg.start + 1..seg.end {
                let j = csr.src[e] as usize;
                let (qe, bj) = (&q[e * h..(e + 1) * h], &b[j * h..(j + 1) * h]);
                for (((o, a), &qv), &bv) in row.iter_mut().zip(ar.iter_mut()).zip(qe).zip(bj) {
                    // Strict: the first maximal edge in CSR order keeps the gradient (PyG's rule).
                    let v = qv + bv;
                    let gt = v > *o;
                    *o = if gt { v } else { *o };
                    *a = if gt { e as u32 } else { *a };
                }
            }
            for (o, &av) in row.iter_mut().zip(&a[i * h..(i + 1) * h]) {
                *o += av;
            }
        });
    (out, arg)
}

/// out_i = A_i + max_{e→i}(Q_e + B_src(e)) (0 for a target without edges) and its argmax.
/// `q`: [E, H]; `b`, `a`: [n, H]; returns ([n, H], argmax). CPU, f32 or f64; no autograd.
pub(crate) fn segment_max_plus_arg(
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
    fn go<T: Elem>(
        q: &Tensor,
        b: &Tensor,
        a: &Tensor,
        csr: &Csr,
        h: usize,
    ) -> candle_core::Result<(Tensor, Vec<u32>)> {
        let (out, arg) = with_slice::<T, _>(q, |q| {
            with_slice::<T, _>(b, |b| with_slice::<T, _>(a, |a| smpa(q, b, a, csr, h)))
        })???;
        Ok((Tensor::from_vec(out, (csr.n, h), q.device())?, arg))
    }
    let (out, arg) = match q.dtype() {
        DType::F32 => go::<f32>(q, b, a, csr, h)?,
        DType::F64 => go::<f64>(q, b, a, csr, h)?,
        d => bail!("segment-max-plus-arg: unsupported dtype {d:?} (f32 or f64)"),
    };
    Ok((out, Arc::new(arg)))
}

/// Backward of [`segment_max_plus_arg`] for the output gradient `g` [n, H]: packed
/// [∂Q (E rows, zero off the argmax); ∂B (n); ∂A (n)], [E + 2n, H].
pub(crate) fn segment_max_plus_arg_bwd(
    g: &Tensor,
    arg: &Argmax,
    csr: &Arc<Csr>,
) -> candle_core::Result<Tensor> {
    let (n, h) = g.dims2()?;
    if n != csr.n || arg.len() != n * h {
        bail!(
            "segment-max-plus-arg-bwd: gradient {:?} and argmax of {} entries do not fit a graph of {} vertices",
            g.dims(),
            arg.len(),
            csr.n
        );
    }
    fn go<T: Elem>(g: &[T], arg: &[u32], csr: &Csr, h: usize) -> Vec<T> {
        let (e, n) = (csr.n_edges(), csr.n);
        let rows = e + 2 * n;
        filled::<T, _>(rows * h, h, |r, row| {
            if r < e {
                // ∂Q_e[c] = g[dst e, c] where e is the argmax, else 0.
                let i = csr.dst[r] as usize;
                let (ar, gr) = (&arg[i * h..(i + 1) * h], &g[i * h..(i + 1) * h]);
                for ((o, &a), &gv) in row.iter_mut().zip(ar).zip(gr) {
                    o.write(if a == r as u32 { gv } else { T::ZERO });
                }
            } else if r < e + n {
                // ∂B_v = Σ over v's outgoing edges of ∂Q_e (from the argmax again: the ∂Q rows
                // are being written by other threads).
                let v = r - e;
                let mut acc = vec![T::ZERO; h];
                for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
                    let ed = csr.src_edges[k] as usize;
                    let i = csr.dst[ed] as usize;
                    let (ar, gr) = (&arg[i * h..(i + 1) * h], &g[i * h..(i + 1) * h]);
                    for ((o, &a), &gv) in acc.iter_mut().zip(ar).zip(gr) {
                        *o += if a == ed as u32 { gv } else { T::ZERO };
                    }
                }
                for (o, &a) in row.iter_mut().zip(&acc) {
                    o.write(a);
                }
            } else {
                let i = r - e - n;
                let live = !csr.seg(i).is_empty();
                for (o, &gv) in row.iter_mut().zip(&g[i * h..(i + 1) * h]) {
                    o.write(if live { gv } else { T::ZERO });
                }
            }
        })
    }
    let dev = g.device().clone();
    let rows = csr.n_edges() + 2 * n;
    match g.dtype() {
        DType::F32 => {
            let v = with_slice::<f32, _>(g, |g| go(g, arg, csr, h))?;
            Tensor::from_vec(v, (rows, h), &dev)
        }
        DType::F64 => {
            let v = with_slice::<f64, _>(g, |g| go(g, arg, csr, h))?;
            Tensor::from_vec(v, (rows, h), &dev)
        }
        d => bail!("segment-max-plus-arg-bwd: unsupported dtype {d:?} (f32 or f64)"),
    }
}
