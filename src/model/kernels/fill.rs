//! Buffers whose every element a kernel writes, made without the zero pass of `vec![0; len]` (and
//! the page clearing behind it) on these tens-of-MB outputs: [`filled`] hands each parallel work
//! item a [`Fill`] writer and checks that it wrote all its slots before the buffer is read.

use std::mem::MaybeUninit;
use std::ops::Range;

use rayon::prelude::*;

/// Elements per parallel work item of the element-wise kernels (256 KB of f32).
pub const ELEMS: usize = 1 << 16;

/// The slots of one work item of [`filled`], written front to back.
pub struct Fill<'a, T> {
    slots: &'a mut [MaybeUninit<T>],
    /// Invariant: `slots[..written]` are initialised.
    written: usize,
}

impl<T> Fill<'_, T> {
    /// Appends `values`, as many as there are slots left (values beyond them are not read).
    #[inline(always)]
    pub fn extend(&mut self, values: impl IntoIterator<Item = T>) {
        let mut k = 0;
        for (o, v) in self.slots[self.written..].iter_mut().zip(values) {
            o.write(v);
            k += 1;
        }
        self.written += k;
    }

    /// Appends one value; panics when every slot is written.
    #[inline(always)]
    pub(crate) fn push(&mut self, v: T) {
        self.slots[self.written].write(v);
        self.written += 1;
    }
}

/// A vector of `len` values written in parallel work items of `chunk` elements (the last one may
/// be shorter): `fill(span, out)` appends the values of elements `span` of the result to `out`.
/// A work item that leaves a slot unwritten panics (before anyone can read the buffer).
pub fn filled<T: Copy + Send, F: Fn(Range<usize>, &mut Fill<'_, T>) + Sync>(
    len: usize,
    chunk: usize,
    fill: F,
) -> Vec<T> {
    let mut v: Vec<T> = Vec::with_capacity(len);
    v.spare_capacity_mut()[..len].par_chunks_mut(chunk).enumerate().for_each(|(k, slots)| {
        let span = k * chunk..k * chunk + slots.len();
        let mut out = Fill { slots, written: 0 };
        fill(span.clone(), &mut out);
        assert_eq!(
            out.written,
            span.len(),
            "filled: elements {span:?} written only up to {}",
            span.start + out.written
        );
    });
    // SAFETY: every work item wrote all of its slots (asserted above; a failed assertion unwinds
    // out of `for_each` before this line), the work items cover the first `len` slots, and
    // T: Copy has no drop glue.
    unsafe { v.set_len(len) };
    v
}

/// A copy of `src` made on all rayon threads (candle's copies run on the calling thread alone).
pub fn par_copy<T: Copy + Send + Sync>(src: &[T]) -> Vec<T> {
    filled(src.len(), ELEMS, |span, out| out.extend(src[span].iter().copied()))
}

/// `s` filled with `v` and returned as initialised (a tile clears its own rows of an output just
/// before it writes them, on its thread, into cache).
pub(crate) fn fill_init<T: Copy>(s: &mut [MaybeUninit<T>], v: T) -> &mut [T] {
    for o in s.iter_mut() {
        o.write(v);
    }
    // SAFETY: every element was written above, and MaybeUninit<T> has T's layout.
    unsafe { &mut *(s as *mut [MaybeUninit<T>] as *mut [T]) }
}
