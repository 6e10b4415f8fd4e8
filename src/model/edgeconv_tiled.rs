//! The fused EdgeConv's edge work, forward and backward, on tiles of destination vertices, for
//! graphs whose edge term is per frame (every EdgeConv of Φ; those of Ψ after the first).
//!
//! Run as whole-array passes, the edge work streams [E, ·] arrays (6 MB each at n = 2000)
//! through memory between kernels, and its edge GEMMs ran at 150–180 GFLOP/s against 270–340
//! for the same shapes on cache-resident operands (benches/README.md). Here one tile of
//! `TILE_VERTICES` destinations (≈ 770 edges at mean degree 6) goes through
//! gather → GEMM → ReLU → GEMM → max (backward: the argmax's sparse products → mask → segment
//! sum → GEMMs → D's backward, with one weight-gradient sum per run of tiles) while its rows sit in L2
//! (≈ 1.2 MB at C′ = 135, H = 128), tiles in parallel, each GEMM single-threaded. D and Q live
//! only in a tile's scratch (the backward gathers D again from x, cheaper than writing and
//! reading back a 6.5 MB array); ∂Q is never formed. Only Hd and the argmax are saved.
//! The values are those of the whole-array kernels up to the GEMMs' blocking: the tests below
//! compare them in f64 across tile boundaries, `tests/model_fast_vs_naive.rs` the whole network.

use std::mem::MaybeUninit;

use candle_core::{bail, DType, Tensor};
use rayon::prelude::*;

use super::edgeconv_sparse::{sparse_dq_products, SparseIn};
use super::graph::Csr;
use super::ops::Elem;
use super::segmax_arg::{with_slice, Argmax};

/// Destinations per tile: small enough that the tile's D, Hd and Q fit the 2 MB L2 together.
const TILE_VERTICES: usize = 128;

/// A raw pointer shared by the tiles, each of which writes only its own rows.
#[derive(Clone, Copy)]
struct Rows<T>(*mut T);
// SAFETY: the tiles write disjoint row ranges (their own edges) and nobody reads them before the
// parallel loop ends.
unsafe impl<T> Send for Rows<T> {}
unsafe impl<T> Sync for Rows<T> {}
impl<T> Rows<T> {
    /// `len` rows of width `w` from row `first` on, uninitialised. Taking `self` whole keeps the
    /// closures from capturing the bare (non-Sync) pointer field.
    ///
    /// SAFETY (caller): the range lies inside the allocation and no other tile takes it.
    unsafe fn take<'a>(self, first: usize, len: usize, w: usize) -> &'a mut [MaybeUninit<T>] {
        std::slice::from_raw_parts_mut(self.0.add(first * w).cast(), len * w)
    }
}

/// `s` filled with `v` and returned as initialised. The tiles clear their own rows of an output
/// just before they write them (on their thread, into cache) instead of a `vec![v; len]` on the
/// calling thread, which left the other threads waiting (≈ 1 MB per output at n = 2000).
fn fill_init<T: Copy>(s: &mut [MaybeUninit<T>], v: T) -> &mut [T] {
    for o in s.iter_mut() {
        o.write(v);
    }
    // SAFETY: every element was written above.
    unsafe { &mut *(s as *mut [MaybeUninit<T>] as *mut [T]) }
}

/// Tile `t`: its destination vertices v0..v1 and their incoming edges e0..e1 (contiguous: the
/// CSR is ordered by destination).
fn tile(csr: &Csr, t: usize) -> (usize, usize, usize, usize) {
    let v0 = t * TILE_VERTICES;
    let v1 = (v0 + TILE_VERTICES).min(csr.n);
    (v0, v1, csr.offsets[v0] as usize, csr.offsets[v1] as usize)
}

/// D = relu(x_src − x_dst) [m, C′] of edges e0..e0+m into `scratch` (reused across tiles), from
/// `x` [n, C′]. Forward and backward both gather it per tile: x is L2/L3-resident (1 MB at
/// n = 2000) where a saved [E, C′] D would be 6.5 MB written once and read back from memory.
fn gather_d<'a, T: Elem>(x: &[T], c: usize, csr: &Csr, e0: usize, m: usize, scratch: &'a mut Vec<T>) -> &'a [T] {
    scratch.clear();
    scratch.reserve(m * c);
    for (le, row) in scratch.spare_capacity_mut()[..m * c].chunks_exact_mut(c).enumerate() {
        let (j, i) = (csr.src[e0 + le] as usize, csr.dst[e0 + le] as usize);
        for ((o, &xj), &xi) in row.iter_mut().zip(&x[j * c..(j + 1) * c]).zip(&x[i * c..(i + 1) * c]) {
            let v = xj - xi;
            o.write(if v > T::ZERO { v } else { T::ZERO });
        }
    }
    // SAFETY: all m·c slots were written above.
    unsafe { scratch.set_len(m * c) };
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
    let hrows = Rows(hd.as_mut_ptr());
    let (out_u, arg_u) = (&mut out.spare_capacity_mut()[..n * h], &mut arg.spare_capacity_mut()[..n * h]);
    out_u.par_chunks_mut(TILE_VERTICES * h).zip(arg_u.par_chunks_mut(TILE_VERTICES * h)).enumerate().for_each_init(
        Vec::new,
        |scratch, (t, (out_u, arg_u))| {
            // 0 and no argmax for a target without edges.
            let (out_t, arg_t) = (fill_init(out_u, T::ZERO), fill_init(arg_u, u32::MAX));
            let (v0, v1, e0, e1) = tile(csr, t);
            let m = e1 - e0;
            if m == 0 {
                return;
            }
            // SAFETY: edges e0..e1 belong to this tile alone (CSR by destination); hd has E rows.
            let hd_u = unsafe { hrows.take(e0, m, h) };
            let d_t = gather_d(x, c, csr, e0, m, scratch);
            // Hd = D W₀ᵇᵀ (written whole by the GEMM), then relu(· + u_dst) in place.
            // SAFETY: m × h output with row stride h inside the tile's rows; operands are
            // m × c (row stride c) and W₀ᵇᵀ read from the [H, C′] row-major w0b.
            let hd_t: &mut [T] =
                unsafe { gemm_fill(hd_u, m, h, c, Mat::rows(d_t.as_ptr(), c), Mat::t_of_rows(w0b.as_ptr(), c)) };
            for (le, row) in hd_t.chunks_exact_mut(h).enumerate() {
                let i = csr.dst[e0 + le] as usize;
                for (o, &ui) in row.iter_mut().zip(&u[i * h..(i + 1) * h]) {
                    let v = *o + ui;
                    *o = if v > T::ZERO { v } else { T::ZERO };
                }
            }
            let mut q: Vec<T> = Vec::with_capacity(m * h);
            // SAFETY: as above with Hd (row stride h) and W₁ᵀ from the [H, H] w1; the GEMM
            // writes all m·h elements of q before the length is set.
            unsafe {
                gemm_into(
                    m,
                    h,
                    h,
                    q.as_mut_ptr(),
                    h,
                    false,
                    Mat::rows(hd_t.as_ptr(), h),
                    Mat::t_of_rows(w1.as_ptr(), h),
                );
                q.set_len(m * h);
            }
            for i in v0..v1 {
                let seg = csr.seg(i);
                if seg.is_empty() {
                    continue;
                }
                let li = i - v0;
                let (row, ar) = (&mut out_t[li * h..(li + 1) * h], &mut arg_t[li * h..(li + 1) * h]);
                for ed in seg.clone() {
                    let j = csr.src[ed] as usize;
                    let qe = &q[(ed - e0) * h..(ed - e0 + 1) * h];
                    let bj = &b[j * h..(j + 1) * h];
                    if ed == seg.start {
                        for (((o, a), &qv), &bv) in row.iter_mut().zip(ar.iter_mut()).zip(qe).zip(bj) {
                            *o = qv + bv;
                            *a = ed as u32;
                        }
                        continue;
                    }
                    for (((o, a), &qv), &bv) in row.iter_mut().zip(ar.iter_mut()).zip(qe).zip(bj) {
                        // Strict: the first maximal edge in CSR order keeps the gradient (PyG's rule).
                        let v = qv + bv;
                        let gt = v > *o;
                        *o = if gt { v } else { *o };
                        *a = if gt { ed as u32 } else { *a };
                    }
                }
                for (o, &av) in row.iter_mut().zip(&a[i * h..(i + 1) * h]) {
                    *o += av;
                }
            }
        },
    );
    // SAFETY: the tiles cover every vertex, hence every edge (offsets[0] = 0, offsets[n] = E), and
    // each wrote all h elements of each of its Hd rows, and all of its rows of out and arg.
    unsafe {
        hd.set_len(e * h);
        out.set_len(n * h);
        arg.set_len(n * h);
    }
    (hd, out, arg)
}

/// One operand of [`gemm_into`]: its pointer and its (column, row) strides.
#[derive(Clone, Copy)]
struct Mat<T>(*const T, isize, isize);

impl<T> Mat<T> {
    /// Row-major with row stride `rs`.
    fn rows(p: *const T, rs: usize) -> Self {
        Mat(p, 1, rs as isize)
    }
    /// The transpose of a row-major matrix with row stride `rs`.
    fn t_of_rows(p: *const T, rs: usize) -> Self {
        Mat(p, rs as isize, 1)
    }
}

/// dst [m, nc] (row-major, row stride `dst_rs`) = lhs·rhs, or += with `accumulate`.
/// Single-threaded: the tiles are the parallel work.
///
/// SAFETY (caller): the operands' ranges are valid for [m, k] and [k, nc] under their strides,
/// dst's for [m, nc], and dst overlaps neither input.
unsafe fn gemm_into<T: 'static + Copy + candle_core::WithDType>(
    m: usize,
    nc: usize,
    k: usize,
    dst: *mut T,
    dst_rs: usize,
    accumulate: bool,
    lhs: Mat<T>,
    rhs: Mat<T>,
) {
    gemm::gemm(
        m,
        nc,
        k,
        dst,
        1,
        dst_rs as isize,
        accumulate,
        lhs.0,
        lhs.1,
        lhs.2,
        rhs.0,
        rhs.1,
        rhs.2,
        T::from_f64(if accumulate { 1.0 } else { 0.0 }),
        T::from_f64(1.0),
        false,
        false,
        false,
        gemm::Parallelism::None,
    );
}

/// `dst` (m rows of width nc, uninitialised) = lhs·rhs, written whole by the GEMM, and returned
/// as initialised: the tiles' Hd and ∂D rows.
///
/// SAFETY (caller): as [`gemm_into`], with `dst.len() == m · nc`.
unsafe fn gemm_fill<T: 'static + Copy + candle_core::WithDType>(
    dst: &mut [MaybeUninit<T>],
    m: usize,
    nc: usize,
    k: usize,
    lhs: Mat<T>,
    rhs: Mat<T>,
) -> &mut [T] {
    debug_assert_eq!(dst.len(), m * nc);
    gemm_into(m, nc, k, dst.as_mut_ptr().cast(), nc, false, lhs, rhs);
    // SAFETY: with accumulate = false the GEMM wrote every element of the m × nc block.
    &mut *(dst as *mut [MaybeUninit<T>] as *mut [T])
}

/// Tensor face of [`forward`]: `x` [n, C′]; `w0b` [H, C′]; `w1` [H, H]; `u`, `a`, `b` [n, H].
/// Returns (Hd, out, argmax). CPU, f32 or f64; no autograd.
pub(crate) fn edge_forward(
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
        let (hd, out, arg) = with_slice::<T, _>(t[0], |x| {
            with_slice::<T, _>(t[1], |w0b| {
                with_slice::<T, _>(t[2], |w1| {
                    with_slice::<T, _>(t[3], |u| {
                        with_slice::<T, _>(t[4], |a| {
                            with_slice::<T, _>(t[5], |b| forward(x, c, w0b, w1, u, a, b, csr, h))
                        })
                    })
                })
            })
        })??????;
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
/// ran, ∂W₁ [H, H] and, accumulated transposed (as Dᵀ∂P the ∂W₀ᵇ GEMM ran at 166 GFLOP/s on one
/// thread, against 121 for ∂Pᵀ D into [H, C′]), ∂W₀ᵇᵀ [C′, H], ∂W₀ᵃᵀ [C′, H] and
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
/// (`segmax_arg::segment_max_plus_arg_bwd_ab`), the input `x` and relu(x) `xr` [n, C′], the saved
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
/// ran which tile: training is reproducible bit for bit at a given `RAYON_NUM_THREADS`. (Slots
/// taken by whichever thread ran a tile were no faster, but not reproducible; fixed groups of two
/// tiles with ∂D saved and summed by source, reproducible for any thread count, made the node
/// ≈ 10 % slower. A `fold` made an accumulator for every split of the tile range and a tree of
/// reductions over them, ≈ 3 % of the node's samples.)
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
        acc.gd.clear();
        acc.gd.reserve(m * c);
        // SAFETY: gw0b_t is [C′, H] (row stride h), ∂P [m, H] and D [m, C′] are the tile's rows;
        // gd has room for the m·c elements of ∂D, and the GEMM writes all of them.
        let gd_t: &mut [T] = unsafe {
            gemm_into(
                c,
                h,
                m,
                acc.gw0b_t.as_mut_ptr(),
                h,
                true,
                Mat::t_of_rows(d_t.as_ptr(), c),
                Mat::rows(dp.as_ptr(), h),
            );
            gemm_fill(
                &mut acc.gd.spare_capacity_mut()[..m * c],
                m,
                c,
                h,
                Mat::rows(dp.as_ptr(), h),
                Mat::rows(b.w0b.as_ptr(), c),
            )
        };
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
    acc.tmp.clear();
    acc.tmp.reserve(nt * c);
    // SAFETY: every operand is a whole row-major block of this tile's rows or a whole weight
    // matrix, with the row strides given; gx_t and the accumulators are this run's own
    // [nt, C′], [C′, H] and [C′, 2H] buffers, tmp has room for nt·c and is written whole
    // (accumulate = false) before it is read.
    unsafe {
        gemm_into(
            nt,
            c,
            2 * h,
            gx_t.as_mut_ptr(),
            c,
            true,
            Mat::rows(gab_t.as_ptr(), 2 * h),
            Mat::rows(b.wab.as_ptr(), c),
        );
        gemm_into(nt, c, h, acc.tmp.as_mut_ptr(), c, false, Mat::rows(gu_t.as_ptr(), h), Mat::rows(b.w0a.as_ptr(), c));
        acc.tmp.set_len(nt * c);
        gemm_into(
            c,
            h,
            nt,
            acc.gw0a_t.as_mut_ptr(),
            h,
            true,
            Mat::t_of_rows(xr_t.as_ptr(), c),
            Mat::rows(gu_t.as_ptr(), h),
        );
        gemm_into(
            c,
            2 * h,
            nt,
            acc.gwab_t.as_mut_ptr(),
            2 * h,
            true,
            Mat::t_of_rows(x_t.as_ptr(), c),
            Mat::rows(gab_t.as_ptr(), 2 * h),
        );
    }
    for ((o, &v), &xv) in gx_t.iter_mut().zip(&acc.tmp).zip(x_t) {
        if xv > T::ZERO {
            *o += v;
        }
    }
}

/// Tensor face of [`backward`]: `g` [n, H], `gab` [n, 2H], `x` and `xr` [n, C′], `hd` [E, H],
/// `w1` [H, H], `w0b` and `w0a` [H, C′], `wab` [2H, C′] (all contiguous after the call makes
/// them so). Returns (∂W₁, ∂u, ∂W₀ᵇ, ∂W₀ᵃ, [∂W_A; ∂W_B], ∂x).
#[allow(clippy::too_many_arguments)]
pub(crate) fn edge_backward(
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
    let t: Vec<Tensor> =
        [g, gab, x, xr, hd, w1, w0b, w0a, wab].iter().map(|t| t.contiguous()).collect::<candle_core::Result<_>>()?;
    fn go<T: Elem + 'static>(
        t: &[Tensor],
        arg: &[u32],
        csr: &Csr,
        c: usize,
        h: usize,
    ) -> candle_core::Result<[Tensor; 6]> {
        let guards: Vec<_> = t.iter().map(|t| t.storage_and_layout()).collect();
        let mut s: Vec<&[T]> = Vec::with_capacity(t.len());
        for (st, l) in &guards {
            let candle_core::Storage::Cpu(cs) = &**st else { bail!("edgeconv-tiled-bwd: CPU tensors only") };
            s.push(super::ops::data::<T>(cs, l, "edgeconv-tiled-bwd")?);
        }
        let out = backward(
            &BackwardIn {
                g: s[0],
                gab: s[1],
                arg,
                x: s[2],
                xr: s[3],
                hd: s[4],
                w1: s[5],
                w0b: s[6],
                w0a: s[7],
                wab: s[8],
            },
            csr,
            c,
            h,
        );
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
    match g.dtype() {
        DType::F32 => go::<f32>(&t, arg, csr, c, h),
        DType::F64 => go::<f64>(&t, arg, csr, c, h),
        dt => bail!("edgeconv-tiled-bwd: unsupported dtype {dt:?} (f32 or f64)"),
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use candle_core::{Device, Tensor};

    use super::super::graph::{kernel_test_graph, ring_test_graph, Csr};
    use super::super::{gemm, ops, segmax_arg};

    /// The whole-array kernels the tiles replace.
    fn reference(
        x: &Tensor,
        w0b: &Tensor,
        w1: &Tensor,
        u: &Tensor,
        a: &Tensor,
        b: &Tensor,
        csr: &Arc<Csr>,
    ) -> (Tensor, Tensor, Vec<u32>) {
        let d = ops::gather_diff_relu(x, csr).unwrap();
        let p = gemm::matmul(&d, &w0b.t().unwrap()).unwrap();
        let hd = ops::edge_hidden(&p, u, csr, 1).unwrap();
        let q = gemm::matmul(&hd, &w1.t().unwrap()).unwrap();
        let (out, arg) = segmax_arg::segment_max_plus_arg(&q, b, a, csr).unwrap();
        (hd, out, arg.to_vec())
    }

    fn max_abs(a: &Tensor, b: &Tensor) -> f64 {
        (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f64>().unwrap()
    }

    #[test]
    fn tiles_equal_the_whole_array_kernels_in_f64() {
        let dev = Device::Cpu;
        for csr in [kernel_test_graph(), ring_test_graph(300)] {
            let (n, c, h) = (csr.n, 7, 5);
            let x = Tensor::randn(0f64, 1.0, (n, c), &dev).unwrap();
            let w0b = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
            let w1 = Tensor::randn(0f64, 1.0, (h, h), &dev).unwrap();
            let [u, a, b] = [0, 1, 2].map(|_| Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap());
            let (hd, out, arg) = super::edge_forward(&x, &w0b, &w1, &u, &a, &b, &csr).unwrap();
            let (hd0, out0, arg0) = reference(&x, &w0b, &w1, &u, &a, &b, &csr);
            assert!(max_abs(&hd, &hd0) < 1e-12, "Hd differs by {}", max_abs(&hd, &hd0));
            assert!(max_abs(&out, &out0) < 1e-12, "out differs by {}", max_abs(&out, &out0));
            assert_eq!(*arg, arg0, "argmax differs (n = {n})");
        }
    }

    #[test]
    fn tiled_backward_equals_the_whole_array_kernels_in_f64() {
        let dev = Device::Cpu;
        // Column blocks of the sparse products: H = 5 single columns only; 70 = 64 + 6 singles;
        // 45 = 32 + 8 + 5 singles; 16 = one 16-block.
        for (csr, h) in [
            (kernel_test_graph(), 5),
            (ring_test_graph(300), 5),
            (ring_test_graph(300), 70),
            (ring_test_graph(300), 45),
            (ring_test_graph(300), 16),
            (ring_test_graph(301), 8),
        ] {
            let (n, c) = (csr.n, 7);
            let x = Tensor::randn(0f64, 1.0, (n, c), &dev).unwrap();
            let w0b = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
            let w1 = Tensor::randn(0f64, 1.0, (h, h), &dev).unwrap();
            let [u, a, b] = [0, 1, 2].map(|_| Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap());
            let (hd, _, arg) = super::edge_forward(&x, &w0b, &w1, &u, &a, &b, &csr).unwrap();
            let d = ops::gather_diff_relu(&x, &csr).unwrap();
            let xr = x.relu().unwrap();
            let w0a = Tensor::randn(0f64, 1.0, (h, c), &dev).unwrap();
            let wab = Tensor::randn(0f64, 1.0, (2 * h, c), &dev).unwrap();
            let g = Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap();
            let gab = segmax_arg::segment_max_plus_arg_bwd_ab(&g, &arg, &csr).unwrap();
            let [gw1, gu, gw0b, gw0a, gwab, gx] =
                super::edge_backward(&g, &gab, &arg, &x, &xr, &hd, &w1, &w0b, &w0a, &wab, &csr).unwrap();
            // Reference: dense ∂Q, then candle products and the out-of-place ReLU backwards.
            let (gq, gab0) = segmax_arg::segment_max_plus_arg_bwd(&g, &arg, &csr).unwrap();
            assert!(max_abs(&gab, &gab0) == 0.0);
            let ghd = gq.matmul(&w1).unwrap();
            let (gpu, ep) = ops::edge_hidden_bwd(&hd, &ghd, &csr, 1).unwrap();
            let (gp, gu0) = (gpu.narrow(0, 0, ep).unwrap(), gpu.narrow(0, ep, n).unwrap());
            let gx_d = ops::gather_diff_relu_bwd(&d, &gp.matmul(&w0b).unwrap(), &csr).unwrap();
            let mask = x.gt(0.0).unwrap().to_dtype(candle_core::DType::F64).unwrap();
            let gx0 = (gx_d + (gu0.matmul(&w0a).unwrap() * mask).unwrap() + gab.matmul(&wab).unwrap()).unwrap();
            let want = [
                (gq.t().unwrap().matmul(&hd).unwrap(), gw1, "dW1"),
                (gu0.clone(), gu, "du"),
                (gp.t().unwrap().matmul(&d).unwrap(), gw0b, "dW0b"),
                (gu0.t().unwrap().matmul(&xr).unwrap(), gw0a, "dW0a"),
                (gab.t().unwrap().matmul(&x).unwrap(), gwab, "dWab"),
                (gx0, gx, "dx"),
            ];
            for (w, got, what) in &want {
                assert!(max_abs(w, got) < 1e-12, "{what} differs by {} (n = {n})", max_abs(w, got));
            }
        }
    }

    #[test]
    fn shapes_that_do_not_fit_are_an_error() {
        let (csr, dev) = (kernel_test_graph(), Device::Cpu);
        let x = Tensor::zeros((csr.n, 4), candle_core::DType::F32, &dev).unwrap();
        let w = Tensor::zeros((3, 5), candle_core::DType::F32, &dev).unwrap();
        let w1 = Tensor::zeros((3, 3), candle_core::DType::F32, &dev).unwrap();
        let v = Tensor::zeros((csr.n, 3), candle_core::DType::F32, &dev).unwrap();
        let err = super::edge_forward(&x, &w, &w1, &v, &v, &v, &csr).unwrap_err();
        assert!(err.to_string().contains("edgeconv-tiled"), "{err}");
    }
}
