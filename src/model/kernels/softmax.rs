//! The rows of the matcher's softmaxes and their backward, with the reductions split into
//! [`LANES`] partial sums (maxima) so that they vectorise.
//!
//! Both flush subnormal outputs and gradients to 0 (a change below 1.2·10⁻³⁸ for f32): Π =
//! softmax(100·S) is mostly such weights, and every later product with Π would pay for them.

use rayon::prelude::*;

use super::Elem;

/// Lanes of the chunked reductions: one AVX-512 register of f32. Splitting the row into this many
/// partial sums (maxima) lets the compiler vectorise loops that strict IEEE order would keep scalar.
const LANES: usize = 16;

fn row_max<T: Elem>(r: &[T]) -> T {
    let mut acc = [r[0]; LANES];
    let chunks = r.chunks_exact(LANES);
    let tail = chunks.remainder();
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a = if v > *a { v } else { *a };
        }
    }
    let mut m = acc[0];
    for &v in acc[1..].iter().chain(tail) {
        m = if v > m { v } else { m };
    }
    m
}

fn dot<T: Elem>(x: &[T], y: &[T]) -> T {
    let mut acc = [T::ZERO; LANES];
    let (cx, cy) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let (tx, ty) = (cx.remainder(), cy.remainder());
    for (a, b) in cx.zip(cy) {
        for ((s, &u), &v) in acc.iter_mut().zip(a).zip(b) {
            *s += u * v;
        }
    }
    let mut s = T::ZERO;
    for v in acc {
        s += v;
    }
    for (&u, &v) in tx.iter().zip(ty) {
        s += u * v;
    }
    s
}

fn sum<T: Elem>(x: &[T]) -> T {
    let mut acc = [T::ZERO; LANES];
    let c = x.chunks_exact(LANES);
    let tail = c.remainder();
    for ch in c {
        for (s, &v) in acc.iter_mut().zip(ch) {
            *s += v;
        }
    }
    let mut s = T::ZERO;
    for &v in acc.iter().chain(tail) {
        s += v;
    }
    s
}

/// `row` ← softmax(k·row), max-subtracted, flushed. k > 0, so max(k·v) = k·max(v) exactly.
pub(crate) fn softmax_row<T: Elem>(row: &mut [T], k: T) {
    let m = row_max(row) * k;
    for v in row.iter_mut() {
        let mut z = *v * k;
        z -= m;
        *v = z.exp();
    }
    let s = sum(row);
    for v in row.iter_mut() {
        *v = (*v / s).flush();
    }
}

/// One row of the backward: o = k·y∘(g − y·g), flushed.
fn softmax_row_bwd<T: Elem>(o: &mut [T], y: &[T], g: &[T], k: T) {
    let d = dot(y, g);
    for ((ov, &yv), &gv) in o.iter_mut().zip(y).zip(g) {
        let mut t = gv;
        t -= d;
        *ov = (yv * t * k).flush();
    }
}

/// ∂S [R, C] of a row softmax of k·S from its result `y` and output gradient `g`.
pub(crate) fn softmax_rows_bwd<T: Elem>(y: &[T], g: &[T], c: usize, k: f64) -> Vec<T> {
    let k = T::from_f64(k);
    let mut out = vec![T::ZERO; y.len()];
    out.par_chunks_mut(c)
        .zip(y.par_chunks(c).zip(g.par_chunks(c)))
        .for_each(|(o, (yr, gr))| softmax_row_bwd(o, yr, gr, k));
    out
}
