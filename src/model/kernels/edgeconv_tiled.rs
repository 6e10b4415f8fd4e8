//! The fused EdgeConv's edge work, forward and backward, on tiles of destination vertices, for
//! graphs whose edge term is per frame (every EdgeConv of Φ; those of Ψ after the first).
//!
//! Run as whole-array passes, the edge work streams [E, ·] arrays (6 MB each at n = 2000)
//! through memory between kernels, and its edge GEMMs ran well below their rate on
//! cache-resident operands (benches/README.md). Here one tile of `TILE_VERTICES` destinations
//! (≈ 770 edges at mean degree 6) goes through gather → GEMM → ReLU → GEMM → max (backward: the
//! argmax's sparse products → mask → segment sum → GEMMs → D's backward, with one weight-gradient
//! sum per run of tiles) while its rows sit in L2 (≈ 1.2 MB at C′ = 135, H = 128), tiles in
//! parallel, each GEMM single-threaded. D and Q live only in a tile's scratch (the backward
//! gathers D again from x, cheaper than writing and reading back a 6.5 MB array); ∂Q is never
//! formed. Only Hd and the argmax are saved. The values are those of the whole-array kernels up
//! to the GEMMs' blocking: the tests below compare them in f64 across tile boundaries,
//! `tests/model/fast_vs_naive.rs` the whole network.

use candle_core::{bail, DType, Tensor};
use rayon::prelude::*;

use super::edgeconv_sparse::{sparse_dq_products, SparseIn};
use super::fill::fill_init;
use super::gemm::{gemm_fill, gemm_into, product_serial, Mat};
use super::relu;
use super::segment_max::{segment_max_row, Argmax};
use super::storage::with_slices;
use super::Elem;
use crate::model::graph::Csr;

/// Destinations per tile: small enough that the tile's D, Hd and Q fit the 2 MB L2 together.
const TILE_VERTICES: usize = 128;

/// Tile `t`: its destination vertices v0..v1 and their incoming edges e0..e1 (contiguous: the
/// CSR is ordered by destination).
fn tile(csr: &Csr, t: usize) -> (usize, usize, usize, usize) {
    let v0 = t * TILE_VERTICES;
    let v1 = (v0 + TILE_VERTICES).min(csr.n);
    (v0, v1, csr.offsets[v0] as usize, csr.offsets[v1] as usize)
}

/// `rows` (E rows of width `w`) split into the tiles' edge rows, tile by tile.
fn tile_rows<'a, U>(mut rows: &'a mut [U], csr: &Csr, w: usize) -> Vec<&'a mut [U]> {
    let tiles = csr.n.div_ceil(TILE_VERTICES);
    let mut out = Vec::with_capacity(tiles);
    for t in 0..tiles {
        let (_, _, e0, e1) = tile(csr, t);
        let (this, rest) = std::mem::take(&mut rows).split_at_mut((e1 - e0) * w);
        out.push(this);
        rows = rest;
    }
    out
}

/// D = relu(x_src − x_dst) [m, C′] of edges e0..e0+m into `scratch` (reused across tiles), from
/// `x` [n, C′]. Forward and backward both gather it per tile: x is L2/L3-resident (1 MB at
/// n = 2000) where a saved [E, C′] D would be 6.5 MB written once and read back from memory.
fn gather_d<'a, T: Elem>(x: &[T], c: usize, csr: &Csr, e0: usize, m: usize, scratch: &'a mut Vec<T>) -> &'a [T] {
    scratch.clear();
    for e in e0..e0 + m {
        let (j, i) = (csr.src[e] as usize, csr.dst[e] as usize);
        scratch.extend(x[j * c..(j + 1) * c].iter().zip(&x[i * c..(i + 1) * c]).map(|(&xj, &xi)| relu(xj - xi)));
    }
    scratch
}

/// Forward of the fused EdgeConv on `csr` (one frame): per tile D = relu(x_src − x_dst) (scratch
/// only), Hd = relu(D W₀ᵇᵀ + u_dst) [E, H], out_i = A_i + max_{e→i}((Hd W₁ᵀ)_e + B_src) [n, H] (0 for a
/// target without edges) and the argmax. `w0b`: [H, C′] and `w1`: [H, H] row-major; `u`, `a`,
/// `b`: [n, H] with their biases added.
#[allow(clippy::too_many_arguments)]
fn forward<T: Elem + 'static>(
    x: &[T],
    c: usize,
    w0b: &[T],
    w1: &[T],
    u: &[T],
    a: &[T],
    b: &[T],
    csr: &Csr,
    h: usize,
) -> (Vec<T>, Vec<T>, Vec<u32>) {
    let (n, e) = (csr.n, csr.n_edges());
    let mut hd: Vec<T> = Vec::with_capacity(e * h);
    let (mut out, mut arg): (Vec<T>, Vec<u32>) = (Vec::with_capacity(n * h), Vec::with_capacity(n * h));
    let hd_tiles = tile_rows(&mut hd.spare_capacity_mut()[..e * h], csr, h);
    let (out_u, arg_u) = (&mut out.spare_capacity_mut()[..n * h], &mut arg.spare_capacity_mut()[..n * h]);
    hd_tiles
        .into_par_iter()
        .zip(out_u.par_chunks_mut(TILE_VERTICES * h))
        .zip(arg_u.par_chunks_mut(TILE_VERTICES * h))
        .enumerate()
        .for_each_init(Vec::new, |scratch, (t, ((hd_u, out_u), arg_u))| {
            // 0 and no argmax for a target without edges.
            let (out_t, arg_t) = (fill_init(out_u, T::ZERO), fill_init(arg_u, u32::MAX));
            let (v0, v1, e0, e1) = tile(csr, t);
            let m = e1 - e0;
            if m == 0 {
                return;
            }
            let d_t = gather_d(x, c, csr, e0, m, scratch);
            // Hd = D W₀ᵇᵀ (written whole by the GEMM), then relu(· + u_dst) in place.
            let hd_t = gemm_fill(hd_u, m, h, c, Mat::rows(d_t, c), Mat::t_of_rows(w0b, c));
            for (le, row) in hd_t.chunks_exact_mut(h).enumerate() {
                let i = csr.dst[e0 + le] as usize;
                for (o, &ui) in row.iter_mut().zip(&u[i * h..(i + 1) * h]) {
                    *o = relu(*o + ui);
                }
            }
            let q = product_serial(m, h, h, Mat::rows(hd_t, h), Mat::t_of_rows(w1, h));
            let q: &[T] = &q;
            for (li, (row, ar)) in out_t.chunks_exact_mut(h).zip(arg_t.chunks_exact_mut(h)).enumerate() {
                let i = v0 + li;
                let msg = move |ed: usize| {
                    let j = csr.src[ed] as usize;
                    q[(ed - e0) * h..(ed - e0 + 1) * h].iter().zip(&b[j * h..(j + 1) * h]).map(|(&qv, &bv)| qv + bv)
                };
                segment_max_row(csr.seg(i), row, ar, msg, Some(&a[i * h..(i + 1) * h]));
            }
            debug_assert_eq!(out_t.len(), (v1 - v0) * h);
        });
    // SAFETY: the tiles cover every vertex, hence every edge (offsets[0] = 0, offsets[n] = E);
    // each tile's GEMM wrote all h elements of each of its Hd rows (`gemm_fill`, skipped only for
    // a tile without edges, which has no Hd rows), and `fill_init` all of its rows of out and arg.
    unsafe {
        hd.set_len(e * h);
        out.set_len(n * h);
        arg.set_len(n * h);
    }
    (hd, out, arg)
}

/// Tensor face of [`forward`]: `x` [n, C′]; `w0b` [H, C′]; `w1` [H, H]; `u`, `a`, `b` [n, H].
/// Returns (Hd, out, argmax). CPU, f32 or f64; no autograd.
pub fn edge_forward(
    x: &Tensor,
    w0b: &Tensor,
    w1: &Tensor,
    u: &Tensor,
    a: &Tensor,
    b: &Tensor,
    csr: &Csr,
) -> candle_core::Result<(Tensor, Tensor, Argmax)> {
    let ((n, c), (h, c2)) = (x.dims2()?, w0b.dims2()?);
    if n != csr.n || c2 != c || w1.dims2()? != (h, h) || [u, a, b].iter().any(|t| t.dims() != [n, h]) {
        bail!(
            "edgeconv-tiled: x {:?}, w0b {:?}, w1 {:?}, u {:?}, a {:?}, b {:?} do not fit a graph of {} vertices",
            x.dims(),
            w0b.dims(),
            w1.dims(),
            u.dims(),
            a.dims(),
            b.dims(),
            csr.n
        );
    }
    fn go<T: Elem + 'static>(
        t: [&Tensor; 6],
        csr: &Csr,
        c: usize,
        h: usize,
    ) -> candle_core::Result<(Tensor, Tensor, Argmax)> {
        let (hd, out, arg) = with_slices::<T, 6, _>(t, "edgeconv-tiled", |[x, w0b, w1, u, a, b]| {
            forward(x, c, w0b, w1, u, a, b, csr, h)
        })?;
        let (dev, n, e) = (t[0].device(), csr.n, csr.n_edges());
        Ok((Tensor::from_vec(hd, (e, h), dev)?, Tensor::from_vec(out, (n, h), dev)?, std::sync::Arc::new(arg)))
    }
    let t = [x, w0b, w1, u, a, b];
    match x.dtype() {
        DType::F32 => go::<f32>(t, csr, c, h),
        DType::F64 => go::<f64>(t, csr, c, h),
        dt => bail!("edgeconv-tiled: unsupported dtype {dt:?} (f32 or f64)"),
    }
}

/// One run's state in the backward's tiles ([`backward`]): the sums of the weight gradients over the tiles it
/// ran, ∂W₁ [H, H] and, accumulated transposed (the GEMM runs faster as Dᵀ∂P than as ∂Pᵀ D into
/// [H, C′], benches/README.md), ∂W₀ᵇᵀ [C′, H], ∂W₀ᵃᵀ [C′, H] and
/// [∂W_A | ∂W_B]ᵀ [C′, 2H]; the sources' share of ∂x [n, C′] (+Σ_{e: src e = v} ∂D_e: sources lie
/// in any tile, so each run sums into its own copy); and the scratch for the tile's ∂P, D, ∂D and
/// ∂u W₀ᵃ.
struct TileAcc<T> {
    gw1: Vec<T>,
    gw0b_t: Vec<T>,
    gw0a_t: Vec<T>,
    gwab_t: Vec<T>,
    gx_src: Vec<T>,
    dp: Vec<T>,
    d: Vec<T>,
    gd: Vec<T>,
    tmp: Vec<T>,
}

impl<T: Elem> TileAcc<T> {
    fn zero(n: usize, c: usize, h: usize) -> Self {
        TileAcc {
            gw1: vec![T::ZERO; h * h],
            gw0b_t: vec![T::ZERO; c * h],
            gw0a_t: vec![T::ZERO; c * h],
            gwab_t: vec![T::ZERO; c * 2 * h],
            gx_src: vec![T::ZERO; n * c],
            dp: Vec::new(),
            d: Vec::new(),
            gd: Vec::new(),
            tmp: Vec::new(),
        }
    }
}

/// What the backward reads: the output gradient `g` [n, H] and [∂A | ∂B] `gab` [n, 2H]
/// (`segment_max::segment_max_plus_arg_bwd_ab`), the input `x` and relu(x) `xr` [n, C′], the saved
/// argmax and Hd [E, H], and the weights, row-major: W₁ [H, H], W₀ᵇ and W₀ᵃ [H, C′],
/// [W_A; W_B] [2H, C′] (A = x W_Aᵀ + b₁, B = x W_Bᵀ).
struct BackwardIn<'a, T> {
    g: &'a [T],
    gab: &'a [T],
    arg: &'a [u32],
    x: &'a [T],
    xr: &'a [T],
    hd: &'a [T],
    w1: &'a [T],
    w0b: &'a [T],
    w0a: &'a [T],
    wab: &'a [T],
}

/// The gradients of one EdgeConv's backward, biases excepted (column sums of ∂u and ∂A).
struct BackwardOut<T> {
    /// ∂W₁ [H, H].
    gw1: Vec<T>,
    /// ∂u [n, H] (u = relu(x) W₀ᵃᵀ + b₀).
    gu: Vec<T>,
    /// ∂W₀ᵇ [H, C′], ∂W₀ᵃ [H, C′], [∂W_A; ∂W_B] [2H, C′].
    gw0b: Vec<T>,
    gw0a: Vec<T>,
    gwab: Vec<T>,
    /// ∂x [n, C′], through D, u, A and B.
    gx: Vec<T>,
}

/// `src` [r, w] row-major, transposed into [w, r].
fn transpose<T: Elem>(src: &[T], r: usize, w: usize) -> Vec<T> {
    let mut out = vec![T::ZERO; r * w];
    for (k, row) in src.chunks_exact(w).enumerate() {
        for (j, &v) in row.iter().enumerate() {
            out[j * r + k] = v;
        }
    }
    out
}

/// Backward of [`forward`] and of the vertex products around it. Per tile of destinations:
/// ∂W₁ += ∂Qᵀ Hd and ∂Hd = ∂Q W₁ from ∂Q's n_tile·H non-zeros ([`sparse_dq_products`]; ∂Q is
/// never formed), ∂P = ∂Hd ∘ 1[Hd > 0], ∂u_i = Σ_{e→i} ∂P_e, D gathered again, ∂W₀ᵇ += ∂Pᵀ D,
/// ∂D = (∂P W₀ᵇ) ∘ 1[D > 0], its targets' share of ∂x (−Σ_{e→i} ∂D_e) and its sources' share
/// (+∂D_e into the run's copy at row src e), so that ∂D never leaves the tile's scratch; then,
/// on the tile's own rows while they are in cache, ∂x += [∂A | ∂B] [W_A; W_B] +
/// (∂u W₀ᵃ) ∘ 1[x > 0], ∂W₀ᵃ += ∂uᵀ relu(x), [∂W_A; ∂W_B] += [∂A | ∂B]ᵀ x. Last, ∂x gets the
/// runs' sources' shares.
///
/// The tiles run in as many contiguous runs as there are rayon threads, each run in order into its
/// own [`TileAcc`] (weight gradients and a copy of ∂x for the sources' share), and the runs' sums
/// are added in run order. So the result depends on the thread count only, not on which thread
/// ran which tile: training is reproducible bit for bit at a given `RAYON_NUM_THREADS` (the
/// alternatives tried and their costs are in benches/README.md).
fn backward<T: Elem + 'static>(b: &BackwardIn<'_, T>, csr: &Csr, c: usize, h: usize) -> BackwardOut<T> {
    let n = csr.n;
    let (mut gu, mut gx): (Vec<T>, Vec<T>) = (Vec::with_capacity(n * h), Vec::with_capacity(n * c));
    let tiles = n.div_ceil(TILE_VERTICES).max(1);
    let per_run = tiles.div_ceil(rayon::current_num_threads().clamp(1, tiles));
    let (gu_u, gx_u) = (&mut gu.spare_capacity_mut()[..n * h], &mut gx.spare_capacity_mut()[..n * c]);
    let accs: Vec<TileAcc<T>> = gu_u
        .par_chunks_mut(per_run * TILE_VERTICES * h)
        .zip(gx_u.par_chunks_mut(per_run * TILE_VERTICES * c))
        .enumerate()
        .map(|(r, (gu_r, gx_r))| {
            let mut acc = TileAcc::zero(n, c, h);
            let run = gu_r.chunks_mut(TILE_VERTICES * h).zip(gx_r.chunks_mut(TILE_VERTICES * c));
            for (k, (gu_u, gx_u)) in run.enumerate() {
                let (gu_t, gx_t) = (fill_init(gu_u, T::ZERO), fill_init(gx_u, T::ZERO));
                backward_tile(b, csr, c, h, r * per_run + k, gu_t, gx_t, &mut acc);
            }
            acc
        })
        .collect();
    // SAFETY: the tiles cover every vertex, and each filled its rows of gu and gx first.
    unsafe {
        gu.set_len(n * h);
        gx.set_len(n * c);
    }
    gx.par_chunks_mut(TILE_VERTICES * c).enumerate().for_each(|(t, gx_t)| {
        let (r0, len) = (t * TILE_VERTICES * c, gx_t.len());
        for a in &accs {
            for (o, &v) in gx_t.iter_mut().zip(&a.gx_src[r0..r0 + len]) {
                *o += v;
            }
        }
    });
    let mut sums = [vec![T::ZERO; h * h], vec![T::ZERO; c * h], vec![T::ZERO; c * h], vec![T::ZERO; c * 2 * h]];
    for a in &accs {
        for (x, y) in sums.iter_mut().zip([&a.gw1, &a.gw0b_t, &a.gw0a_t, &a.gwab_t]) {
            x.iter_mut().zip(y).for_each(|(x, &y)| *x += y);
        }
    }
    let [gw1, gw0b_t, gw0a_t, gwab_t] = sums;
    BackwardOut {
        gw1,
        gu,
        gw0b: transpose(&gw0b_t, c, h),
        gw0a: transpose(&gw0a_t, c, h),
        gwab: transpose(&gwab_t, c, 2 * h),
        gx,
    }
}

/// One tile `t` of [`backward`]: writes its rows `gu_t` [n_tile, H] and `gx_t` [n_tile, C′]
/// (targets' share and vertex products) and adds to its run's `acc`.
#[allow(clippy::too_many_arguments)]
fn backward_tile<T: Elem + 'static>(
    b: &BackwardIn<'_, T>,
    csr: &Csr,
    c: usize,
    h: usize,
    t: usize,
    gu_t: &mut [T],
    gx_t: &mut [T],
    acc: &mut TileAcc<T>,
) {
    let (v0, v1, e0, e1) = tile(csr, t);
    let m = e1 - e0;
    if m > 0 {
        let dp = sparse_dq_products(
            &SparseIn { g: b.g, arg: b.arg, hd_t: &b.hd[e0 * h..e1 * h], w1: b.w1 },
            csr,
            v0..v1,
            e0,
            h,
            &mut acc.gw1,
            gu_t,
            &mut acc.dp,
        );
        let d_t = gather_d(b.x, c, csr, e0, m, &mut acc.d);
        // ∂W₀ᵇᵀ += Dᵀ ∂P ([C′, H]), and ∂D = ∂P W₀ᵇ written whole into the scratch.
        gemm_into(c, h, m, &mut acc.gw0b_t, h, true, Mat::t_of_rows(d_t, c), Mat::rows(dp, h));
        acc.gd.clear();
        acc.gd.reserve(m * c);
        let gd_t = gemm_fill(&mut acc.gd.spare_capacity_mut()[..m * c], m, c, h, Mat::rows(dp, h), Mat::rows(b.w0b, c));
        for (o, &dv) in gd_t.iter_mut().zip(d_t) {
            *o = if dv > T::ZERO { *o } else { T::ZERO };
        }
        // The targets' share: −Σ_{e→i} ∂D_e, for this tile's rows of ∂x.
        for (li, row) in gx_t.chunks_exact_mut(c).enumerate() {
            for ed in csr.seg(v0 + li) {
                for (o, &v) in row.iter_mut().zip(&gd_t[(ed - e0) * c..(ed - e0 + 1) * c]) {
                    *o -= v;
                }
            }
        }
        // The sources' share, into this run's copy.
        for (le, gd_e) in gd_t.chunks_exact(c).enumerate() {
            let j = csr.src[e0 + le] as usize;
            for (o, &v) in acc.gx_src[j * c..(j + 1) * c].iter_mut().zip(gd_e) {
                *o += v;
            }
        }
    }
    // The vertex products, on the tile's rows (a tile without incoming edges still has ∂B from
    // the edges it sends).
    let nt = v1 - v0;
    let (x_t, xr_t) = (&b.x[v0 * c..v1 * c], &b.xr[v0 * c..v1 * c]);
    let gab_t = &b.gab[v0 * 2 * h..v1 * 2 * h];
    gemm_into(nt, c, 2 * h, gx_t, c, true, Mat::rows(gab_t, 2 * h), Mat::rows(b.wab, c));
    acc.tmp.clear();
    acc.tmp.reserve(nt * c);
    let tmp = gemm_fill(&mut acc.tmp.spare_capacity_mut()[..nt * c], nt, c, h, Mat::rows(gu_t, h), Mat::rows(b.w0a, c));
    gemm_into(c, h, nt, &mut acc.gw0a_t, h, true, Mat::t_of_rows(xr_t, c), Mat::rows(gu_t, h));
    gemm_into(c, 2 * h, nt, &mut acc.gwab_t, 2 * h, true, Mat::t_of_rows(x_t, c), Mat::rows(gab_t, 2 * h));
    for ((o, &v), &xv) in gx_t.iter_mut().zip(&*tmp).zip(x_t) {
        if xv > T::ZERO {
            *o += v;
        }
    }
}

/// Tensor face of [`backward`]: `g` [n, H], `gab` [n, 2H], `x` and `xr` [n, C′], `hd` [E, H],
/// `w1` [H, H], `w0b` and `w0a` [H, C′], `wab` [2H, C′] (all contiguous after the call makes
/// them so). Returns (∂W₁, ∂u, ∂W₀ᵇ, ∂W₀ᵃ, [∂W_A; ∂W_B], ∂x).
#[allow(clippy::too_many_arguments)]
pub fn edge_backward(
    g: &Tensor,
    gab: &Tensor,
    arg: &Argmax,
    x: &Tensor,
    xr: &Tensor,
    hd: &Tensor,
    w1: &Tensor,
    w0b: &Tensor,
    w0a: &Tensor,
    wab: &Tensor,
    csr: &Csr,
) -> candle_core::Result<[Tensor; 6]> {
    let ((n, h), (nx, c), e) = (g.dims2()?, x.dims2()?, csr.n_edges());
    if n != csr.n
        || nx != n
        || arg.len() != n * h
        || gab.dims() != [n, 2 * h]
        || xr.dims() != [n, c]
        || hd.dims() != [e, h]
        || w1.dims() != [h, h]
        || w0b.dims() != [h, c]
        || w0a.dims() != [h, c]
        || wab.dims() != [2 * h, c]
    {
        bail!(
            "edgeconv-tiled-bwd: g {:?}, gab {:?}, x {:?}, xr {:?}, hd {:?}, w1 {:?}, w0b {:?}, w0a {:?}, wab {:?} do not fit a graph of {} vertices, {} edges",
            g.dims(), gab.dims(), x.dims(), xr.dims(), hd.dims(), w1.dims(), w0b.dims(), w0a.dims(), wab.dims(), csr.n, e
        );
    }
    fn go<T: Elem + 'static>(
        t: [&Tensor; 9],
        arg: &[u32],
        csr: &Csr,
        c: usize,
        h: usize,
    ) -> candle_core::Result<[Tensor; 6]> {
        let out = with_slices::<T, 9, _>(t, "edgeconv-tiled-bwd", |[g, gab, x, xr, hd, w1, w0b, w0a, wab]| {
            backward(&BackwardIn { g, gab, arg, x, xr, hd, w1, w0b, w0a, wab }, csr, c, h)
        })?;
        let (dev, n) = (t[0].device(), csr.n);
        Ok([
            Tensor::from_vec(out.gw1, (h, h), dev)?,
            Tensor::from_vec(out.gu, (n, h), dev)?,
            Tensor::from_vec(out.gw0b, (h, c), dev)?,
            Tensor::from_vec(out.gw0a, (h, c), dev)?,
            Tensor::from_vec(out.gwab, (2 * h, c), dev)?,
            Tensor::from_vec(out.gx, (n, c), dev)?,
        ])
    }
    let t = [g, gab, x, xr, hd, w1, w0b, w0a, wab];
    match g.dtype() {
        DType::F32 => go::<f32>(t, arg, csr, c, h),
        DType::F64 => go::<f64>(t, arg, csr, c, h),
        dt => bail!("edgeconv-tiled-bwd: unsupported dtype {dt:?} (f32 or f64)"),
    }
}
