//! The max's backward inside one tile of the fused EdgeConv ([`super::edgeconv_tiled`]): the two
//! products of ∂Q, whose only non-zeros are the n_tile·H picks of the argmax (one edge per target
//! and channel), done sparse (2·n_tile·H² multiply-adds instead of 2·m·H² for the dense ∂Q of
//! m ≈ 6·n_tile edges). Portable kernels over `Elem`, and for f32 on AVX-512 builds explicit
//! 512-bit ones for the 64-column blocks: LLVM keeps the portable loops to 256-bit vectors on this
//! CPU (its `prefer-256-bit` tuning), and the 512-bit kernels are faster (benches/README.md).

use super::Elem;
use crate::model::graph::Csr;

/// What the sparse products read: the output gradient `g` [n, H] and the argmax [n, H] (edge ids,
/// `u32::MAX` for a target without edges), the tile's Hd rows `hd_t` [m, H] and W₁ [H, H].
pub struct SparseIn<'a, T> {
    pub g: &'a [T],
    pub arg: &'a [u32],
    pub hd_t: &'a [T],
    pub w1: &'a [T],
}

/// The non-zeros of one tile's ∂Q (the max passes g to one edge per target and channel),
/// grouped by edge: for local edge `le`, the channels whose max it won and the gradient each
/// brings, so that ∂Hd accumulates row by row in registers. (∂W₁ reads the same non-zeros by
/// channel straight from g and the argmax, whose tile rows are in L1/L2; a second, transposed
/// pick list written column by column cost more than it saved.)
pub struct Picks<T> {
    /// Channels per row: every channel in `chan` is below it.
    h: usize,
    start: Vec<u32>,
    chan: Vec<u32>,
    grad: Vec<T>,
}

impl<T: Elem> Picks<T> {
    pub fn new(g: &[T], arg: &[u32], verts: std::ops::Range<usize>, e0: usize, m: usize, h: usize) -> Self {
        let mut start = vec![0u32; m + 1];
        for &a in &arg[verts.start * h..verts.end * h] {
            if a != u32::MAX {
                start[a as usize - e0 + 1] += 1;
            }
        }
        for k in 0..m {
            start[k + 1] += start[k];
        }
        let total = start[m] as usize;
        let (mut chan, mut grad) = (vec![0u32; total], vec![T::ZERO; total]);
        let mut next = start.clone();
        for i in verts {
            for (c, (&a, &gv)) in arg[i * h..(i + 1) * h].iter().zip(&g[i * h..(i + 1) * h]).enumerate() {
                if a != u32::MAX {
                    let p = &mut next[a as usize - e0];
                    chan[*p as usize] = c as u32;
                    grad[*p as usize] = gv;
                    *p += 1;
                }
            }
        }
        Picks { h, start, chan, grad }
    }

    fn of(&self, le: usize) -> std::ops::Range<usize> {
        self.start[le] as usize..self.start[le + 1] as usize
    }
}

/// `W` values from `p` on as an array, without the bounds check of a slice (in the inner loops).
///
/// # Safety
/// `p..p + W` lies inside one live slice that nobody writes while the array is borrowed.
#[inline(always)]
unsafe fn row<'a, T, const W: usize>(p: *const T) -> &'a [T; W] {
    // SAFETY: as the caller promises; [T; W] has the layout of W consecutive T.
    unsafe { &*(p as *const [T; W]) }
}

/// Columns cb..cb+W of ∂P = (∂Q W₁) ∘ 1[Hd > 0] (row le: Σ over its picks of g·W₁[c, :], then
/// masked), written into `dp`, and of ∂u_i = Σ_{e→i} ∂P_e, written into `gu_t`: the mask and
/// the segment sum ride on the row while it is in registers. Picks are taken two at a time into
/// two sets of accumulators, so that consecutive multiply-adds do not wait on each other (one
/// chain is bound by the FMA latency, 4 cycles a pick).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn sparse_dp_block<T: Elem, const W: usize>(
    pk: &Picks<T>,
    w1: &[T],
    hd_t: &[T],
    dp: &mut [T],
    gu_t: &mut [T],
    csr: &Csr,
    v0: usize,
    e0: usize,
    h: usize,
    cb: usize,
) {
    // The unchecked row reads below need these; checked once per call (not per pick), so that
    // this safe function stays sound for any caller.
    assert!(cb + W <= h && w1.len() >= h * h && pk.h <= h, "edgeconv-sparse: block {cb}+{W} of width {h}");
    debug_assert!(dp.len() == hd_t.len());
    for (li, gu_row) in gu_t.chunks_exact_mut(h).enumerate() {
        let mut sum = [T::ZERO; W];
        for ed in csr.seg(v0 + li) {
            let le = ed - e0;
            let (chan, grad) = (&pk.chan[pk.of(le)], &pk.grad[pk.of(le)]);
            let (mut a0, mut a1) = ([T::ZERO; W], [T::ZERO; W]);
            let pairs = chan.len() / 2;
            for q in 0..pairs {
                let (c0, c1) = (chan[2 * q] as usize, chan[2 * q + 1] as usize);
                let (g0, g1) = (grad[2 * q], grad[2 * q + 1]);
                debug_assert!(c0 < h && c1 < h);
                // SAFETY: channels are < pk.h ≤ h (Picks::new, asserted above), so row c, columns
                // cb..cb+W lie in W₁ (w1.len() ≥ h·h and cb + W ≤ h, asserted above).
                let (r0, r1) =
                    unsafe { (row::<T, W>(w1.as_ptr().add(c0 * h + cb)), row::<T, W>(w1.as_ptr().add(c1 * h + cb))) };
                for k in 0..W {
                    a0[k] = g0.mul_add_fast(r0[k], a0[k]);
                    a1[k] = g1.mul_add_fast(r1[k], a1[k]);
                }
            }
            if chan.len() % 2 == 1 {
                let (c0, g0) = (chan[chan.len() - 1] as usize, grad[chan.len() - 1]);
                debug_assert!(c0 < h);
                // SAFETY: as above.
                let r0 = unsafe { row::<T, W>(w1.as_ptr().add(c0 * h + cb)) };
                for k in 0..W {
                    a0[k] = g0.mul_add_fast(r0[k], a0[k]);
                }
            }
            let (hr, out): (&[T; W], &mut [T; W]) =
                (hd_t[le * h + cb..][..W].try_into().unwrap(), (&mut dp[le * h + cb..][..W]).try_into().unwrap());
            for k in 0..W {
                let v = if hr[k] > T::ZERO { a0[k] + a1[k] } else { T::ZERO };
                out[k] = v;
                sum[k] += v;
            }
        }
        gu_row[cb..cb + W].copy_from_slice(&sum);
    }
}

/// Target i's pick in channel c for ∂W₁: its winning edge, local to the tile (edges e0..e0 + m),
/// and the gradient it brings. A target without edges has no pick: its slot reads row 0 with a
/// zero gradient.
#[inline(always)]
fn pick<T: Elem>(g: &[T], arg: &[u32], i: usize, c: usize, e0: usize, m: usize, h: usize) -> (usize, T) {
    let a = arg[i * h + c];
    if a == u32::MAX {
        (0, T::ZERO)
    } else {
        let le = a as usize - e0;
        assert!(le < m, "edgeconv-tiled-bwd: argmax {a} outside the tile's edges");
        (le, g[i * h + c])
    }
}

/// Targets per group of [`sparse_dw1_block`]: their incoming edges' Hd rows (≈ 16 · 6 · 256 B =
/// 24 KB at W = 64) stay in L1 while all H channels read them.
const DW1_GROUP: usize = 16;

/// Columns cb..cb+W of ∂W₁ += ∂Qᵀ Hd: per group of [`DW1_GROUP`] targets, row c accumulates
/// g[i, c] · Hd[argmax(i, c)] over the group's targets i in registers (two chains, as in
/// [`sparse_dp_block`]) and is added to ∂W₁ once per group: over the whole tile at once, each
/// channel's picks would read Hd rows scattered over the tile's 400 KB from L2 (benches/README.md
/// has the rates of both and of a read-modify-write of ∂W₁ per pick).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn sparse_dw1_block<T: Elem, const W: usize>(
    g: &[T],
    arg: &[u32],
    verts: std::ops::Range<usize>,
    e0: usize,
    m: usize,
    hd_t: &[T],
    gw1: &mut [T],
    h: usize,
    cb: usize,
) {
    // As in `sparse_dp_block`: what the unchecked row reads need (`pick` checks the rows < m).
    assert!(cb + W <= h && hd_t.len() >= m * h, "edgeconv-sparse: block {cb}+{W} of width {h}");
    let pick = |i: usize, c: usize| pick(g, arg, i, c, e0, m, h);
    for i0 in verts.clone().step_by(DW1_GROUP) {
        let i1 = (i0 + DW1_GROUP).min(verts.end);
        for c in 0..h {
            let (mut a0, mut a1) = ([T::ZERO; W], [T::ZERO; W]);
            let mut i = i0;
            while i + 1 < i1 {
                let ((l0, g0), (l1, g1)) = (pick(i, c), pick(i + 1, c));
                // SAFETY: l0, l1 < m (checked in `pick`), and cb + W ≤ h.
                let (r0, r1) = unsafe {
                    (row::<T, W>(hd_t.as_ptr().add(l0 * h + cb)), row::<T, W>(hd_t.as_ptr().add(l1 * h + cb)))
                };
                for k in 0..W {
                    a0[k] = g0.mul_add_fast(r0[k], a0[k]);
                    a1[k] = g1.mul_add_fast(r1[k], a1[k]);
                }
                i += 2;
            }
            if i < i1 {
                let (l0, g0) = pick(i, c);
                // SAFETY: as above.
                let r0 = unsafe { row::<T, W>(hd_t.as_ptr().add(l0 * h + cb)) };
                for k in 0..W {
                    a0[k] = g0.mul_add_fast(r0[k], a0[k]);
                }
            }
            for (k, o) in gw1[c * h + cb..c * h + cb + W].iter_mut().enumerate() {
                *o += a0[k] + a1[k];
            }
        }
    }
}

/// The two products of the tile's ∂Q, sparse (2·n_tile·H² multiply-adds instead of 2·m·H²):
/// ∂W₁ += ∂Qᵀ Hd, and ∂P = (∂Q W₁) ∘ 1[Hd > 0] [m, H] returned, with ∂u of the tile's targets
/// written into `gu_t` [n_tile, H].
#[allow(clippy::too_many_arguments)]
pub fn sparse_dq_products<'a, T: Elem + 'static>(
    b: &SparseIn<'_, T>,
    csr: &Csr,
    verts: std::ops::Range<usize>,
    e0: usize,
    h: usize,
    gw1: &mut [T],
    gu_t: &mut [T],
    dp: &'a mut Vec<T>,
) -> &'a [T] {
    let (hd_t, m) = (b.hd_t, b.hd_t.len() / h);
    let pk = Picks::new(b.g, b.arg, verts.clone(), e0, m, h);
    // Reused across tiles and grown only: every row is written below (each edge has a target in
    // the tile, and the blocks cover all columns), so no zero pass.
    if dp.len() < m * h {
        dp.resize(m * h, T::ZERO);
    }
    let dp = &mut dp[..m * h];
    // Column blocks of 64 (two sets of 64 accumulators in registers; a 64-column block of W₁ or
    // ∂W₁, 32 KB at H = 128, in L1), then one each of 32, 16 and 8 for what is left, then single
    // columns: every block is one pass over the picks, so a width below 64 (the demo's H = 32)
    // must not fall through to one pass per column (slower than dense GEMMs, benches/README.md).
    let mut cb = 0;
    macro_rules! block {
        ($w:literal) => {{
            sparse_dp_block::<T, $w>(&pk, b.w1, hd_t, dp, gu_t, csr, verts.start, e0, h, cb);
            sparse_dw1_block::<T, $w>(b.g, b.arg, verts.clone(), e0, m, hd_t, gw1, h, cb);
            cb += $w;
        }};
    }
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    if let Some(mut f) = zmm::F32::of(b, &pk, dp, gu_t, gw1) {
        while h - cb >= 64 {
            // SAFETY: cb + 64 ≤ h; the slices have the shapes `zmm::F32::of` checked.
            unsafe {
                zmm::dp_block64(&mut f, csr, verts.start, e0, h, cb);
                zmm::dw1_block64(&mut f, verts.clone(), e0, m, h, cb);
            }
            cb += 64;
        }
    }
    while h - cb >= 64 {
        block!(64);
    }
    if h - cb >= 32 {
        block!(32);
    }
    if h - cb >= 16 {
        block!(16);
    }
    if h - cb >= 8 {
        block!(8);
    }
    while cb < h {
        block!(1);
    }
    dp
}

/// The 64-column blocks of [`sparse_dp_block`] and [`sparse_dw1_block`] for f32 in explicit
/// 512-bit vectors: the same two chains and the same order of operations (fused multiply-adds as
/// `mul_add_fast` on an FMA build), so they give the same values as the portable kernels, bit
/// for bit.
#[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
#[allow(clippy::needless_range_loop)] // k indexes the accumulators and the vector offset 16·k together
mod zmm {
    use std::any::TypeId;
    use std::arch::x86_64::*;

    use super::{pick, Csr, Elem, Picks, SparseIn, DW1_GROUP};

    /// f32 views of one tile's operands and outputs.
    pub(super) struct F32<'a> {
        g: &'a [f32],
        arg: &'a [u32],
        hd_t: &'a [f32],
        w1: &'a [f32],
        start: &'a [u32],
        chan: &'a [u32],
        grad: &'a [f32],
        dp: &'a mut [f32],
        gu_t: &'a mut [f32],
        gw1: &'a mut [f32],
    }

    /// `s` as f32.
    ///
    /// # Safety
    /// T is f32.
    unsafe fn view<T>(s: &[T]) -> &[f32] {
        // SAFETY: T is f32 (the caller's promise), so the slice is one of f32 as it stands.
        unsafe { std::slice::from_raw_parts(s.as_ptr().cast(), s.len()) }
    }
    /// `s` as f32.
    ///
    /// # Safety
    /// T is f32.
    unsafe fn view_mut<T>(s: &mut [T]) -> &mut [f32] {
        // SAFETY: as in `view`; the exclusive borrow passes on to the result.
        unsafe { std::slice::from_raw_parts_mut(s.as_mut_ptr().cast(), s.len()) }
    }

    impl<'a> F32<'a> {
        /// The views when T is f32 and the shapes are those [`super::sparse_dq_products`] passes
        /// (W₁ and ∂W₁ [H, H], ∂P as Hd, ∂u whole rows), else None.
        pub(super) fn of<T: Elem + 'static>(
            b: &'a SparseIn<'_, T>,
            pk: &'a Picks<T>,
            dp: &'a mut [T],
            gu_t: &'a mut [T],
            gw1: &'a mut [T],
        ) -> Option<Self> {
            let h = (b.w1.len() as f64).sqrt() as usize;
            let m = pk.start.len() - 1;
            if TypeId::of::<T>() != TypeId::of::<f32>()
                || h * h != b.w1.len()
                || gw1.len() != h * h
                || b.hd_t.len() != m * h
                || dp.len() != m * h
                || !gu_t.len().is_multiple_of(h)
                || pk.chan.len() != pk.grad.len()
            {
                return None;
            }
            // SAFETY: T is f32 (checked above).
            unsafe {
                Some(F32 {
                    g: view(b.g),
                    arg: b.arg,
                    hd_t: view(b.hd_t),
                    w1: view(b.w1),
                    start: &pk.start,
                    chan: &pk.chan,
                    grad: view(&pk.grad),
                    dp: view_mut(dp),
                    gu_t: view_mut(gu_t),
                    gw1: view_mut(gw1),
                })
            }
        }
    }

    /// [`super::sparse_dp_block`] with W = 64: 4 vectors per chain.
    ///
    /// # Safety
    /// cb + 64 ≤ h; the tile's targets v0.. have their incoming edges in e0..e0 + m (the CSR of
    /// the tile), and every pick's channel is < h (`Picks::new`).
    pub(super) unsafe fn dp_block64(f: &mut F32<'_>, csr: &Csr, v0: usize, e0: usize, h: usize, cb: usize) {
        // SAFETY: every pointer below is a row of W₁, Hd, ∂P or ∂u at columns cb..cb + 64 ≤ h of a
        // row inside its slice (channels < h, local edges < m, the tile's own targets, as the
        // caller promises), and the pick indices p stay below `start[le + 1]` ≤ the picks' count.
        unsafe {
            let zero = _mm512_setzero_ps();
            for li in 0..f.gu_t.len() / h {
                let mut sum = [zero; 4];
                for ed in csr.seg(v0 + li) {
                    let le = ed - e0;
                    debug_assert!(le + 1 < f.start.len());
                    let (s1, mut p) = (f.start[le + 1] as usize, f.start[le] as usize);
                    let (mut a0, mut a1) = ([zero; 4], [zero; 4]);
                    while p + 1 < s1 {
                        let (c0, c1) = (*f.chan.get_unchecked(p) as usize, *f.chan.get_unchecked(p + 1) as usize);
                        debug_assert!(c0 < h && c1 < h);
                        let (g0, g1) =
                            (_mm512_set1_ps(*f.grad.get_unchecked(p)), _mm512_set1_ps(*f.grad.get_unchecked(p + 1)));
                        let (r0, r1) = (f.w1.as_ptr().add(c0 * h + cb), f.w1.as_ptr().add(c1 * h + cb));
                        for k in 0..4 {
                            a0[k] = _mm512_fmadd_ps(g0, _mm512_loadu_ps(r0.add(16 * k)), a0[k]);
                            a1[k] = _mm512_fmadd_ps(g1, _mm512_loadu_ps(r1.add(16 * k)), a1[k]);
                        }
                        p += 2;
                    }
                    if p < s1 {
                        let c0 = *f.chan.get_unchecked(p) as usize;
                        debug_assert!(c0 < h);
                        let (g0, r0) = (_mm512_set1_ps(*f.grad.get_unchecked(p)), f.w1.as_ptr().add(c0 * h + cb));
                        for k in 0..4 {
                            a0[k] = _mm512_fmadd_ps(g0, _mm512_loadu_ps(r0.add(16 * k)), a0[k]);
                        }
                    }
                    let (hr, o) = (f.hd_t.as_ptr().add(le * h + cb), f.dp.as_mut_ptr().add(le * h + cb));
                    for k in 0..4 {
                        let live = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(_mm512_loadu_ps(hr.add(16 * k)), zero);
                        let v = _mm512_maskz_add_ps(live, a0[k], a1[k]);
                        _mm512_storeu_ps(o.add(16 * k), v);
                        sum[k] = _mm512_add_ps(sum[k], v);
                    }
                }
                for (k, s) in sum.iter().enumerate() {
                    _mm512_storeu_ps(f.gu_t.as_mut_ptr().add(li * h + cb + 16 * k), *s);
                }
            }
        }
    }

    /// [`super::sparse_dw1_block`] with W = 64.
    ///
    /// # Safety
    /// cb + 64 ≤ h, and `verts` are the tile's targets (rows of g and arg).
    pub(super) unsafe fn dw1_block64(
        f: &mut F32<'_>,
        verts: std::ops::Range<usize>,
        e0: usize,
        m: usize,
        h: usize,
        cb: usize,
    ) {
        // SAFETY: the Hd rows read are local edges l < m (checked in `pick`) at columns
        // cb..cb + 64 ≤ h, and the ∂W₁ rows written are channels c < h at the same columns.
        unsafe {
            let zero = _mm512_setzero_ps();
            let (g, arg) = (f.g, f.arg);
            let pick = |i: usize, c: usize| pick(g, arg, i, c, e0, m, h);
            for i0 in verts.clone().step_by(DW1_GROUP) {
                let i1 = (i0 + DW1_GROUP).min(verts.end);
                for c in 0..h {
                    let (mut a0, mut a1) = ([zero; 4], [zero; 4]);
                    let mut i = i0;
                    while i + 1 < i1 {
                        let ((l0, g0), (l1, g1)) = (pick(i, c), pick(i + 1, c));
                        let (r0, r1) = (f.hd_t.as_ptr().add(l0 * h + cb), f.hd_t.as_ptr().add(l1 * h + cb));
                        let (g0, g1) = (_mm512_set1_ps(g0), _mm512_set1_ps(g1));
                        for k in 0..4 {
                            a0[k] = _mm512_fmadd_ps(g0, _mm512_loadu_ps(r0.add(16 * k)), a0[k]);
                            a1[k] = _mm512_fmadd_ps(g1, _mm512_loadu_ps(r1.add(16 * k)), a1[k]);
                        }
                        i += 2;
                    }
                    if i < i1 {
                        let (l0, g0) = pick(i, c);
                        let (r0, g0) = (f.hd_t.as_ptr().add(l0 * h + cb), _mm512_set1_ps(g0));
                        for k in 0..4 {
                            a0[k] = _mm512_fmadd_ps(g0, _mm512_loadu_ps(r0.add(16 * k)), a0[k]);
                        }
                    }
                    let o = f.gw1.as_mut_ptr().add(c * h + cb);
                    for k in 0..4 {
                        _mm512_storeu_ps(
                            o.add(16 * k),
                            _mm512_add_ps(_mm512_loadu_ps(o.add(16 * k)), _mm512_add_ps(a0[k], a1[k])),
                        );
                    }
                }
            }
        }
    }
}
