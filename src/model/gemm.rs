//! Matrix products for the fused edge layers, written into fresh unzeroed buffers.
//!
//! candle's CPU matmul zero-fills its output (`vec![0; m·n]`) before the GEMM overwrites it; for
//! the [E, H] products of the EdgeConvs (6 MB each at n = 2000) that memset alone was 7 % of Φ's
//! forward+backward (benches/README.md). Here the GEMM writes every element itself.

use candle_core::{DType, Layout, Storage, Tensor};

use super::ops::Elem;

/// a · b for 2-D `a` [m, k] and `b` [k, n] with any strides (transposed views included).
/// CPU f32/f64 take the direct path; everything else is candle's matmul.
pub fn matmul(a: &Tensor, b: &Tensor) -> candle_core::Result<Tensor> {
    let direct = a.device().is_cpu() && a.rank() == 2 && b.rank() == 2 && a.dtype() == b.dtype();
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
    check_extent(da.len(), la, "lhs")?;
    check_extent(db.len(), lb, "rhs")?;
    let (sa_, sb_) = (la.stride(), lb.stride());
    // SAFETY: both operands' element ranges were checked against their buffers.
    let out = unsafe {
        product(
            m,
            n,
            k,
            (da.as_ptr().add(la.start_offset()), sa_[0] as isize, sa_[1] as isize),
            (db.as_ptr().add(lb.start_offset()), sb_[0] as isize, sb_[1] as isize),
        )
    };
    Tensor::from_vec(out, (m, n), a.device())
}

/// a·b [m, n] row-major for `a` [m, k] and `b` [k, n], each given as (pointer, row stride, column
/// stride), in a fresh buffer that the GEMM writes whole (no zero pass); on all rayon threads when
/// the product is large enough to pay for them.
///
/// SAFETY (caller): every element the strides reach for those shapes lies inside its allocation.
pub(crate) unsafe fn product<T: Elem + 'static>(
    m: usize,
    n: usize,
    k: usize,
    a: (*const T, isize, isize),
    b: (*const T, isize, isize),
) -> Vec<T> {
    let mut out: Vec<T> = Vec::with_capacity(m * n);
    let threads = rayon::current_num_threads();
    let par =
        if threads > 1 && m * n * k >= 1 << 16 { gemm::Parallelism::Rayon(threads) } else { gemm::Parallelism::None };
    // SAFETY: operands as the caller promises; the output has m·n slots in row-major order (row
    // stride n, column stride 1); with read_dst = false the GEMM writes each of them (dst = beta ·
    // a·b) without reading, after which the length is set.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            out.as_mut_ptr(),
            1,
            n as isize,
            false,
            a.0,
            a.2,
            a.1,
            b.0,
            b.2,
            b.1,
            T::from_f64(0.0),
            T::from_f64(1.0),
            false,
            false,
            false,
            par,
        );
        out.set_len(m * n);
    }
    out
}

/// The last element a 2-D layout reaches must lie inside the buffer.
fn check_extent(len: usize, l: &Layout, what: &str) -> candle_core::Result<()> {
    let (d, s) = (l.dims(), l.stride());
    let last = l.start_offset() + (d[0] - 1) * s[0] + (d[1] - 1) * s[1];
    if last >= len {
        candle_core::bail!("gemm: {what} layout {l:?} reaches past its buffer of {len}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Tensor};

    fn close(got: &Tensor, want: &Tensor) {
        assert_eq!(got.dims(), want.dims());
        let err = (got - want).unwrap().abs().unwrap().max_all().unwrap();
        let err = err.to_dtype(candle_core::DType::F64).unwrap().to_scalar::<f64>().unwrap();
        assert!(err < 1e-9, "max error {err}");
    }

    #[test]
    fn equals_candle_for_plain_transposed_and_narrowed_operands() {
        let dev = Device::Cpu;
        let a = Tensor::randn(0f64, 1.0, (300, 40), &dev).unwrap();
        let w = Tensor::randn(0f64, 1.0, (90, 40), &dev).unwrap();
        // a·wᵀ, a·(row block of w)ᵀ, aᵀ·a, a narrowed in rows.
        let cases = [
            (a.clone(), w.t().unwrap()),
            (a.clone(), w.narrow(0, 30, 20).unwrap().t().unwrap()),
            (a.t().unwrap(), a.clone()),
            (a.narrow(0, 7, 100).unwrap(), w.narrow(1, 0, 40).unwrap().t().unwrap()),
        ];
        for (x, y) in &cases {
            close(&super::matmul(x, y).unwrap(), &x.matmul(y).unwrap());
        }
        let (x, y) = (a.to_dtype(candle_core::DType::F32).unwrap(), w.to_dtype(candle_core::DType::F32).unwrap());
        let got = super::matmul(&x, &y.t().unwrap()).unwrap();
        let want = x.matmul(&y.t().unwrap()).unwrap();
        let err = (got - want).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(err < 1e-4, "f32 error {err}");
    }
}
