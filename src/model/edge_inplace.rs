//! In-place and segment kernels of the fused EdgeConv's backward (CPU, f32 and f64, outside
//! autograd).
//!
//! The [E, H] edge tensors are the largest of a step (49 MB each at n = 2000 with 8 frames); a
//! kernel that writes over a buffer nobody else holds saves an allocation and a write stream:
//! ∂P = ∂Hd ∘ 1[Hd > 0] over ∂Hd. Callers pass tensors they just created (GEMM outputs), so no
//! other tensor sees the change. (The forward's relu(P + u_dst) now runs inside the tiles of
//! `model::edgeconv_tiled`.)

use std::sync::Arc;

use candle_core::{backend::BackendStorage, bail, CpuStorage, DType, InplaceOp2, Layout, Tensor};
use rayon::prelude::*;

use super::graph::Csr;
use super::ops::{data as slice, Elem};

fn slice_mut<'a, T: Elem>(
    s: &'a mut CpuStorage,
    l: &Layout,
    op: &str,
) -> candle_core::Result<&'a mut [T]> {
    let (a, z) = match l.contiguous_offsets() {
        Some(r) => r,
        None => bail!("{op}: output must be contiguous"),
    };
    match T::storage_mut(s) {
        Some(v) => Ok(&mut v[a..z]),
        None => bail!("{op}: storage is not of the kernel's type"),
    }
}

macro_rules! by_dtype {
    ($name:expr, $dt:expr, $f:ident ( $($arg:expr),* )) => {
        match $dt {
            DType::F32 => $f::<f32>($($arg),*),
            DType::F64 => $f::<f64>($($arg),*),
            d => bail!("{}: unsupported dtype {d:?} (f32 or f64)", $name),
        }
    };
}

struct MaskPositive;

fn mp<T: Elem>(
    s1: &mut CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
) -> candle_core::Result<()> {
    let r = slice::<T>(s2, l2, "mask-positive")?;
    let g = slice_mut::<T>(s1, l1, "mask-positive")?;
    g.par_chunks_mut(4096)
        .zip(r.par_chunks(4096))
        .for_each(|(gc, rc)| {
            for (o, &rv) in gc.iter_mut().zip(rc) {
                *o = if rv > T::ZERO { *o } else { T::ZERO };
            }
        });
    Ok(())
}

impl InplaceOp2 for MaskPositive {
    fn name(&self) -> &'static str {
        "mask-positive"
    }
    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<()> {
        if l1.dims() != l2.dims() {
            bail!("mask-positive: {:?} masked by {:?}", l1.dims(), l2.dims());
        }
        by_dtype!(self.name(), s1.dtype(), mp(s1, l1, s2, l2))
    }
}

/// g ← g ∘ 1[r > 0] (the ReLU backward from the ReLU's output `r`). `g` must be fresh.
pub(crate) fn mask_positive_inplace(g: &Tensor, r: &Tensor) -> candle_core::Result<()> {
    g.inplace_op2(&r.contiguous()?, &MaskPositive)
}

/// Σ over each target's incoming edges: [E, H] → [n, H] (0 for a target without edges).
pub(crate) fn segment_sum(m: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    let (e, h) = m.dims2()?;
    if e != csr.n_edges() {
        bail!("segment-sum: {e} rows for a graph of {} edges", csr.n_edges());
    }
    fn go<T: Elem>(m: &Tensor, csr: &Csr, h: usize) -> candle_core::Result<Tensor> {
        let m = m.contiguous()?;
        let (g, l) = m.storage_and_layout();
        let src = match &*g {
            candle_core::Storage::Cpu(s) => slice::<T>(s, l, "segment-sum")?,
            _ => bail!("segment-sum: CPU tensors only"),
        };
        let mut out = vec![T::ZERO; csr.n * h];
        out.par_chunks_mut(h).enumerate().for_each(|(i, row)| {
            for e in csr.seg(i) {
                for (o, &v) in row.iter_mut().zip(&src[e * h..(e + 1) * h]) {
                    *o += v;
                }
            }
        });
        Tensor::from_vec(out, (csr.n, h), m.device())
    }
    by_dtype!("segment-sum", m.dtype(), go(m, csr, h))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::graph::kernel_test_graph;
    use crate::model::ops;
    use candle_core::Device;

    /// The in-place mask and the segment sum equal the out-of-place backward they replace
    /// (frames = 1), bit for bit.
    #[test]
    fn in_place_kernels_equal_the_out_of_place_ones() {
        let csr = kernel_test_graph();
        let (n, e, h) = (csr.n, csr.n_edges(), 3);
        let dev = Device::Cpu;
        let p = Tensor::randn(0f64, 1.0, (e, h), &dev).unwrap();
        let u = Tensor::randn(0f64, 1.0, (n, h), &dev).unwrap();
        let want = ops::edge_hidden(&p, &u, &csr, 1).unwrap();
        let hd = want.copy().unwrap();

        let g = Tensor::randn(0f64, 1.0, (e, h), &dev).unwrap();
        let (packed, ep) = ops::edge_hidden_bwd(&want, &g, &csr, 1).unwrap();
        let gp = g.copy().unwrap();
        mask_positive_inplace(&gp, &hd).unwrap();
        let gu = segment_sum(&gp, &csr).unwrap();
        assert_eq!(
            gp.to_vec2::<f64>().unwrap(),
            packed.narrow(0, 0, ep).unwrap().to_vec2::<f64>().unwrap()
        );
        assert_eq!(
            gu.to_vec2::<f64>().unwrap(),
            packed.narrow(0, ep, n).unwrap().to_vec2::<f64>().unwrap()
        );
    }
}
