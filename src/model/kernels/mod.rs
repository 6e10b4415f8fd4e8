//! The numeric kernels under the custom ops, on plain slices (CPU, f32 and f64): the one
//! segment max, the tiled and sparse EdgeConv, the GEMM calls, the split-K weight gradients, the
//! softmax rows and their vectorisable exp, and the glue they share: `Elem`, typed views of
//! candle's CPU storage (`storage`) and buffers written without a zero pass (`fill`).
//!
//! Nothing here is an autograd node; [`super::ops`] wraps these kernels as candle ops. Only
//! [`gemm::matmul`] is public (the timing examples measure the GEMM rate with it).

#[doc(hidden)]
pub mod edgeconv_sparse;
#[doc(hidden)]
pub mod edgeconv_tiled;
#[doc(hidden)]
pub mod fast_exp;
#[doc(hidden)]
pub mod fill;
pub mod gemm;
pub mod portable;
#[doc(hidden)]
pub mod segment_max;
pub(crate) mod softmax;
#[doc(hidden)]
pub mod split_k;
#[doc(hidden)]
pub mod storage;

use candle_core::{CpuStorage, WithDType};

/// Scalar types the kernels run in.
pub trait Elem:
    WithDType
    + PartialOrd
    + std::ops::AddAssign
    + std::ops::SubAssign
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::DivAssign
    + Send
    + Sync
{
    /// 0 in this type.
    const ZERO: Self;
    /// eˣ in this type.
    fn exp(self) -> Self;
    /// self·a + b: one fused multiply-add where the build targets FMA (the native build does),
    /// else a multiply and an add (`mul_add` without hardware FMA is a slow libm call).
    fn mul_add_fast(self, a: Self, b: Self) -> Self;
    /// `self`, or 0 when it is subnormal. x86 arithmetic on subnormals is ~10× slower, and every
    /// later product with such a matrix pays for it; the change is below the smallest normal.
    fn flush(self) -> Self;
    /// The storage's data when it holds this type (for in-place kernels; candle has no mutable
    /// slice accessor).
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]>;
}

/// The two impls differ only in the type, the storage variant and the exp.
macro_rules! impl_elem {
    ($t:ty, $variant:ident, $exp:path) => {
        impl Elem for $t {
            const ZERO: Self = 0.0;
            #[inline(always)]
            fn mul_add_fast(self, a: Self, b: Self) -> Self {
                #[cfg(target_feature = "fma")]
                return self.mul_add(a, b);
                #[cfg(not(target_feature = "fma"))]
                return self * a + b;
            }
            fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]> {
                match s {
                    CpuStorage::$variant(v) => Some(v),
                    _ => None,
                }
            }
            #[inline(always)]
            fn flush(self) -> Self {
                if self.abs() < <$t>::MIN_POSITIVE {
                    0.0
                } else {
                    self
                }
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $exp(self)
            }
        }
    };
}

// f32: [`fast_exp::exp_f32`] (vectorisable; 0 where the value would be subnormal); f64: libm's.
impl_elem!(f32, F32, fast_exp::exp_f32);
impl_elem!(f64, F64, f64::exp);

/// `v` where it is positive, else 0 (also for −0 and NaN).
#[inline]
pub(crate) fn relu<T: Elem>(v: T) -> T {
    if v > T::ZERO {
        v
    } else {
        T::ZERO
    }
}
