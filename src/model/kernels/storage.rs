//! Typed views of candle's CPU storage: the slices the kernels read.

use candle_core::{bail, CpuStorage, Layout, Storage, Tensor, WithDType};

/// The contiguous data of a CPU storage under `l`.
pub fn data<'a, T: WithDType>(s: &'a CpuStorage, l: &Layout, op: &str) -> candle_core::Result<&'a [T]> {
    let d = s.as_slice::<T>()?;
    match l.contiguous_offsets() {
        Some((a, b)) => Ok(&d[a..b]),
        None => bail!("{op}: input must be contiguous"),
    }
}

/// (rows, columns) of a 2-D layout.
pub fn dims2(l: &Layout, op: &str, what: &str) -> candle_core::Result<(usize, usize)> {
    match l.shape().dims() {
        [r, c] => Ok((*r, *c)),
        d => bail!("{op}: {what} must be 2-D, got shape {d:?}"),
    }
}

/// `$f::<f32>` or `$f::<f64>` by the dtype of storage `$s`; another dtype is an error of op `$op`.
macro_rules! dispatch {
    ($op:expr, $s:expr, $f:ident ( $($arg:expr),* )) => {
        match $s.dtype() {
            candle_core::DType::F32 => $f::<f32>($($arg),*),
            candle_core::DType::F64 => $f::<f64>($($arg),*),
            d => candle_core::bail!("{}: unsupported dtype {d:?} (f32 or f64)", $op),
        }
    };
}
pub(crate) use dispatch;

/// `f` on the contiguous CPU data of all `tensors` at once (each made contiguous first), for
/// kernels outside the autograd graph that read several tensors.
pub fn with_slices<T: WithDType, const N: usize, R>(
    tensors: [&Tensor; N],
    op: &str,
    f: impl FnOnce([&[T]; N]) -> R,
) -> candle_core::Result<R> {
    let tensors = tensors.map(|t| t.contiguous());
    let mut owned = Vec::with_capacity(N);
    for t in tensors {
        owned.push(t?);
    }
    let guards: Vec<_> = owned.iter().map(|t| t.storage_and_layout()).collect();
    let mut slices: [&[T]; N] = [&[]; N];
    for (s, (g, l)) in slices.iter_mut().zip(&guards) {
        let Storage::Cpu(cs) = &**g else { bail!("{op}: CPU tensors only") };
        *s = data::<T>(cs, l, op)?;
    }
    Ok(f(slices))
}
