//! Matrix products through the `gemm` crate, written into unzeroed buffers or accumulated in
//! place: [`matmul`] for tensors, and for slices `product` (a fresh buffer, on all threads when
//! large), `product_serial`, `gemm_fill` and `gemm_into` (single-threaded, for the tiles,
//! which are the parallel work themselves).
//!
//! candle's CPU matmul zero-fills its output (`vec![0; m·n]`) before the GEMM overwrites it; for
//! the [E, H] products of the EdgeConvs that memset was a measurable share of Φ's
//! forward+backward (benches/README.md). Here the GEMM writes every element itself. The operands
//! are slices with strides (`Mat`), checked against the shapes before the one unsafe call.

use std::mem::MaybeUninit;

use candle_core::{DType, Storage, Tensor};

use super::Elem;

/// A GEMM operand: a slice and the row and column strides of the matrix it holds.
#[derive(Clone, Copy)]
pub struct Mat<'a, T> {
    data: &'a [T],
    rs: usize,
    cs: usize,
}

impl<'a, T> Mat<'a, T> {
    /// Row-major with row stride `rs`.
    pub fn rows(data: &'a [T], rs: usize) -> Self {
        Mat { data, rs, cs: 1 }
    }
    /// The transpose of row-major data with row stride `rs`.
    pub(crate) fn t_of_rows(data: &'a [T], rs: usize) -> Self {
        Mat { data, rs: 1, cs: rs }
    }
    /// Any strides: element (r, c) is `data[r·rs + c·cs]`.
    pub(crate) fn strided(data: &'a [T], rs: usize, cs: usize) -> Self {
        Mat { data, rs, cs }
    }
    /// Panics unless every element of an `r` × `c` matrix under these strides lies in the slice.
    fn check(&self, r: usize, c: usize, what: &str) {
        if r > 0 && c > 0 {
            let last = (r - 1) * self.rs + (c - 1) * self.cs;
            assert!(last < self.data.len(), "gemm: {what} [{r}, {c}] reaches element {last} of {}", self.data.len());
        }
    }
}

/// dst = lhs·rhs (`accumulate` false) or dst += lhs·rhs, dst [m, nc] at `dst` with row stride
/// `dst_rs` and column stride 1, lhs [m, k], rhs [k, nc].
///
/// # Safety
/// `dst` is valid for writes (and, with `accumulate`, reads) of `dst_len` elements, overlaps
/// neither operand, and (m − 1)·dst_rs + nc ≤ `dst_len` when m, nc > 0.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_raw<T: Elem + 'static>(
    (m, nc, k): (usize, usize, usize),
    dst: *mut T,
    dst_rs: usize,
    accumulate: bool,
    lhs: Mat<'_, T>,
    rhs: Mat<'_, T>,
    par: gemm::Parallelism,
) {
    lhs.check(m, k, "lhs");
    rhs.check(k, nc, "rhs");
    // SAFETY: both operands' elements lie inside their slices (checked just above), dst's as the
    // caller promises; with `accumulate` false the GEMM writes each element of dst (dst = 0·dst +
    // lhs·rhs) without reading it.
    unsafe {
        gemm::gemm(
            m,
            nc,
            k,
            dst,
            1,
            dst_rs as isize,
            accumulate,
            lhs.data.as_ptr(),
            lhs.cs as isize,
            lhs.rs as isize,
            rhs.data.as_ptr(),
            rhs.cs as isize,
            rhs.rs as isize,
            T::from_f64(if accumulate { 1.0 } else { 0.0 }),
            T::from_f64(1.0),
            false,
            false,
            false,
            par,
        )
    }
}

/// dst [m, nc] (row-major, row stride `dst_rs`) = lhs·rhs, or += with `accumulate`, on the calling
/// thread. Panics when a matrix does not fit its slice.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_into<T: Elem + 'static>(
    m: usize,
    nc: usize,
    k: usize,
    dst: &mut [T],
    dst_rs: usize,
    accumulate: bool,
    lhs: Mat<'_, T>,
    rhs: Mat<'_, T>,
) {
    assert!(m == 0 || nc == 0 || (m - 1) * dst_rs + nc <= dst.len(), "gemm: dst [{m}, {nc}] does not fit");
    // SAFETY: dst is an exclusive borrow (so it overlaps neither shared operand) and holds the
    // [m, nc] block (asserted above).
    unsafe { gemm_raw((m, nc, k), dst.as_mut_ptr(), dst_rs, accumulate, lhs, rhs, gemm::Parallelism::None) }
}

/// `dst` (m rows of width nc, uninitialised, `dst.len() == m · nc`) = lhs·rhs, returned as
/// initialised.
fn fill_with<'d, T: Elem + 'static>(
    dst: &'d mut [MaybeUninit<T>],
    (m, nc, k): (usize, usize, usize),
    lhs: Mat<'_, T>,
    rhs: Mat<'_, T>,
    par: gemm::Parallelism,
) -> &'d mut [T] {
    assert_eq!(dst.len(), m * nc, "gemm: dst of {} elements for [{m}, {nc}]", dst.len());
    // SAFETY: dst is an exclusive borrow of exactly the [m, nc] block (asserted above), row
    // stride nc; MaybeUninit<T> has T's layout, and the GEMM only writes it (accumulate false).
    unsafe { gemm_raw((m, nc, k), dst.as_mut_ptr().cast(), nc, false, lhs, rhs, par) };
    // SAFETY: with accumulate false the GEMM wrote every element of the m × nc block.
    unsafe { &mut *(dst as *mut [MaybeUninit<T>] as *mut [T]) }
}

/// `dst` (m rows of width nc, uninitialised) = lhs·rhs on the calling thread, returned as
/// initialised: the tiles' Hd and ∂D rows.
pub(crate) fn gemm_fill<'d, T: Elem + 'static>(
    dst: &'d mut [MaybeUninit<T>],
    m: usize,
    nc: usize,
    k: usize,
    lhs: Mat<'_, T>,
    rhs: Mat<'_, T>,
) -> &'d mut [T] {
    fill_with(dst, (m, nc, k), lhs, rhs, gemm::Parallelism::None)
}

/// a·b [m, n] row-major for `a` [m, k] and `b` [k, n] in a fresh buffer that the GEMM writes
/// whole (no zero pass), under `par`.
fn fresh<T: Elem + 'static>(
    m: usize,
    n: usize,
    k: usize,
    a: Mat<'_, T>,
    b: Mat<'_, T>,
    par: gemm::Parallelism,
) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(m * n);
    fill_with(&mut out.spare_capacity_mut()[..m * n], (m, n, k), a, b, par);
    // SAFETY: `fill_with` initialised the first m·n slots.
    unsafe { out.set_len(m * n) };
    out
}

/// a·b [m, n] in a fresh buffer, on all rayon threads when the product is large enough to pay
/// for them.
pub fn product<T: Elem + 'static>(m: usize, n: usize, k: usize, a: Mat<'_, T>, b: Mat<'_, T>) -> Vec<T> {
    let threads = rayon::current_num_threads();
    let par =
        if threads > 1 && m * n * k >= 1 << 16 { gemm::Parallelism::Rayon(threads) } else { gemm::Parallelism::None };
    fresh(m, n, k, a, b, par)
}

/// a·b [m, n] in a fresh buffer, on the calling thread.
pub(crate) fn product_serial<T: Elem + 'static>(m: usize, n: usize, k: usize, a: Mat<'_, T>, b: Mat<'_, T>) -> Vec<T> {
    fresh(m, n, k, a, b, gemm::Parallelism::None)
}

/// a · b for 2-D `a` [m, k] and `b` [k, n] with any strides (transposed views included).
/// CPU f32/f64 take the direct path; everything else is candle's matmul.
pub fn matmul(a: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let direct = super::portable::kernels_serve(a.device()) && a.rank() == 2 && b.rank() == 2 && a.dtype() == b.dtype();
    if !direct {
        return a.matmul(b);
    }
    let ((m, k), (k2, n)) = (a.dims2()?, b.dims2()?);
    if k != k2 || m == 0 || n == 0 || k == 0 {
        return a.matmul(b);
    }
    match a.dtype() {
        DType::F32 => go::<f32>(a, b, m, k, n),
        DType::F64 => go::<f64>(a, b, m, k, n),
        _ => a.matmul(b),
    }
}

fn go<T: Elem + 'static>(a: &Tensor, b: &Tensor, m: usize, k: usize, n: usize) -> candle_core::Result<Tensor> {
    let (ga, la) = a.storage_and_layout();
    let (gb, lb) = b.storage_and_layout();
    let (Storage::Cpu(sa), Storage::Cpu(sb)) = (&*ga, &*gb) else {
        return a.matmul(b);
    };
    let (da, db) = (sa.as_slice::<T>()?, sb.as_slice::<T>()?);
    let operand = |d: &'_ [T], l: &candle_core::Layout, what: &str| -> candle_core::Result<()> {
        // The last element a 2-D layout reaches must lie inside the buffer.
        let (dims, s) = (l.dims(), l.stride());
        let last = l.start_offset() + (dims[0] - 1) * s[0] + (dims[1] - 1) * s[1];
        if last >= d.len() {
            candle_core::bail!("gemm: {what} layout {l:?} reaches past its buffer of {}", d.len());
        }
        Ok(())
    };
    operand(da, la, "lhs")?;
    operand(db, lb, "rhs")?;
    let (sa_, sb_) = (la.stride(), lb.stride());
    let out = product(
        m,
        n,
        k,
        Mat::strided(&da[la.start_offset()..], sa_[0], sa_[1]),
        Mat::strided(&db[lb.start_offset()..], sb_[0], sb_[1]),
    );
    Tensor::from_vec(out, (m, n), a.device())
}
