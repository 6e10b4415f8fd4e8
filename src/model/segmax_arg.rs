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
use super::ops::{self, Elem};

/// Argmax edge per (target, channel), row-major [n, H]; `u32::MAX` for a target without edges.
pub(crate) type Argmax = Arc<Vec<u32>>;

/// Contiguous CPU data of `t` as `&[T]`.
pub(crate) fn with_slice<T: Elem, R>(t: &Tensor, f: impl FnOnce(&[T]) -> R) -> candle_core::Result<R> {
    let t = t.contiguous()?;
    let (g, l) = t.storage_and_layout();
    match &*g {
        candle_core::Storage::Cpu(s) => Ok(f(ops::data::<T>(s, l, "segmax-arg")?)),
        _ => bail!("segmax-arg: CPU tensors only"),
    }
}

fn smpa<T: Elem>(q: &[T], b: &[T], a: &[T], csr: &Csr, h: usize) -> (Vec<T>, Vec<u32>) {
    let n = csr.n;
    let mut arg = vec![u32::MAX; n * h];
    let mut out = vec![T::ZERO; n * h];
    out.par_chunks_mut(h).zip(arg.par_chunks_mut(h)).enumerate().for_each(|(i, (row, ar))| {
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
    fn go<T: Elem>(q: &Tensor, b: &Tensor, a: &Tensor, csr: &Csr, h: usize) -> candle_core::Result<(Tensor, Vec<u32>)> {
        let (out, arg) =
            with_slice::<T, _>(q, |q| with_slice::<T, _>(b, |b| with_slice::<T, _>(a, |a| smpa(q, b, a, csr, h))))???;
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

/// Backward of [`segment_max_plus_arg`] for the output gradient `g` [n, H]: ∂Q [E, H] (zero off
/// the argmax) and [∂A | ∂B] [n, 2H], side by side because both meet the same input x next.
pub(crate) fn segment_max_plus_arg_bwd(
    g: &Tensor,
    arg: &Argmax,
    csr: &Arc<Csr>,
) -> candle_core::Result<(Tensor, Tensor)> {
    let (n, h) = bwd_dims(g, arg, csr)?;
    fn go<T: Elem>(g: &[T], arg: &[u32], csr: &Csr, h: usize) -> (Vec<T>, Vec<T>) {
        // ∂Q_e[c] = g[dst e, c] where e is the argmax, else 0.
        let gq = ops::filled::<T, _>(csr.n_edges() * h, h, |e, row| {
            let i = csr.dst[e] as usize;
            let (ar, gr) = (&arg[i * h..(i + 1) * h], &g[i * h..(i + 1) * h]);
            for ((o, &a), &gv) in row.iter_mut().zip(ar).zip(gr) {
                o.write(if a == e as u32 { gv } else { T::ZERO });
            }
        });
        let gab = gab_from_arg(g, arg, csr, h);
        (gq, gab)
    }
    let dev = g.device().clone();
    let e = csr.n_edges();
    macro_rules! run {
        ($t:ty) => {{
            let (gq, gab) = with_slice::<$t, _>(g, |g| go(g, arg, csr, h))?;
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
    ops::filled::<T, _>(csr.n * 2 * h, 2 * h, |v, row| {
        let (ga, gb) = row.split_at_mut(h);
        let live = !csr.seg(v).is_empty();
        for (o, &gv) in ga.iter_mut().zip(&g[v * h..(v + 1) * h]) {
            o.write(if live { gv } else { T::ZERO });
        }
        let mut acc = vec![T::ZERO; h];
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let ed = csr.src_edges[k] as usize;
            let i = csr.dst[ed] as usize;
            for ((o, &a), &gv) in acc.iter_mut().zip(&arg[i * h..(i + 1) * h]).zip(&g[i * h..(i + 1) * h]) {
                *o += if a == ed as u32 { gv } else { T::ZERO };
            }
        }
        for (o, &a) in gb.iter_mut().zip(&acc) {
            o.write(a);
        }
    })
}

/// Only the [∂A | ∂B] half of [`segment_max_plus_arg_bwd`] (the tiled backward builds ∂Q per tile).
pub(crate) fn segment_max_plus_arg_bwd_ab(g: &Tensor, arg: &Argmax, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    let (n, h) = bwd_dims(g, arg, csr)?;
    match g.dtype() {
        DType::F32 => {
            Tensor::from_vec(with_slice::<f32, _>(g, |g| gab_from_arg(g, arg, csr, h))?, (n, 2 * h), g.device())
        }
        DType::F64 => {
            Tensor::from_vec(with_slice::<f64, _>(g, |g| gab_from_arg(g, arg, csr, h))?, (n, 2 * h), g.device())
        }
        d => bail!("segment-max-plus-arg-bwd: unsupported dtype {d:?} (f32 or f64)"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::graph::kernel_test_graph;
    use candle_core::Device;
    use rand::{Rng, SeedableRng};

    fn rand_t(rng: &mut rand_chacha::ChaCha8Rng, r: usize, c: usize) -> Tensor {
        let v: Vec<f64> = (0..r * c).map(|_| rng.gen_range(-1.0..1.0)).collect();
        Tensor::from_vec(v, (r, c), &Device::Cpu).unwrap()
    }

    fn loss(q: &Tensor, b: &Tensor, a: &Tensor, w: &Tensor, csr: &Arc<Csr>) -> f64 {
        let (out, _) = segment_max_plus_arg(q, b, a, csr).unwrap();
        (out * w).unwrap().sum_all().unwrap().to_scalar::<f64>().unwrap()
    }

    /// Central differences of L = Σ w ∘ out in every input entry, against the backward (f64;
    /// exact away from ties, which random inputs do not have).
    #[test]
    fn gradients_match_finite_differences_with_an_isolated_vertex() {
        let csr = kernel_test_graph();
        let (n, e, h) = (csr.n, csr.n_edges(), 4);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (q, b, a, w) =
            (rand_t(&mut rng, e, h), rand_t(&mut rng, n, h), rand_t(&mut rng, n, h), rand_t(&mut rng, n, h));
        let (out, arg) = segment_max_plus_arg(&q, &b, &a, &csr).unwrap();
        let out = out.to_vec2::<f64>().unwrap();
        assert!(out[3].iter().chain(&out[4]).all(|&v| v == 0.0), "no incoming edges → 0");
        assert!(arg[3 * h..5 * h].iter().all(|&x| x == u32::MAX));
        let (gq, gab) = segment_max_plus_arg_bwd(&w, &arg, &csr).unwrap();
        let (gq, gab) = (gq.to_vec2::<f64>().unwrap(), gab.to_vec2::<f64>().unwrap());
        let eps = 1e-6;
        let mut worst = 0f64;
        for (which, rows) in [(0, e), (1, n), (2, n)] {
            for r in 0..rows {
                for c in 0..h {
                    let bump = |d: f64| {
                        let mut ts = [q.clone(), b.clone(), a.clone()];
                        let mut v = ts[which].to_vec2::<f64>().unwrap();
                        v[r][c] += d;
                        ts[which] = Tensor::new(v, &Device::Cpu).unwrap();
                        loss(&ts[0], &ts[1], &ts[2], &w, &csr)
                    };
                    let fd = (bump(eps) - bump(-eps)) / (2.0 * eps);
                    let an = match which {
                        0 => gq[r][c],
                        1 => gab[r][h + c],
                        _ => gab[r][c],
                    };
                    worst = worst.max((fd - an).abs());
                }
            }
        }
        println!("segment-max-plus-arg: worst |finite difference − backward| = {worst:.2e}");
        assert!(worst < 1e-8, "worst gradient error {worst:e}");
    }
}
