//! Channel-wise max of edge messages over each target's incoming edges (the reference
//! EdgeConv's aggregation), with the gradient to the first maximal edge; and the same from
//! candle ops for any device.

use std::sync::Arc;

use crate::model::graph::Csr;
use crate::model::kernels::segment_max::{scatter_to_argmax, segment_max_rows};
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;
use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

/// Channel-wise max of edge messages over each target's incoming edges.
/// `messages`: [E, H] in CSR edge order of `csr`; returns [n, H]; a target without edges gets 0.
/// Off the CPU this runs [`segment_max_reference`].
pub fn segment_max(messages: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(messages.device()) {
        return segment_max_reference(messages, csr);
    }
    messages.contiguous()?.apply_op1(SegmentMax(csr.clone()))
}

/// [`segment_max`] from candle ops only (any device): the messages gathered into a neighbour
/// table padded with −∞ (never with repeated neighbours, which would tie), `max` over the table,
/// 0 for targets without edges. candle's `max` backward gives the gradient to every tied entry;
/// between distinct real messages ties have probability zero.
pub fn segment_max_reference(messages: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    let (e, h) = messages.dims2()?;
    if e != csr.n_edges() {
        bail!("segment-max: {e} messages for a graph with {} edges", csr.n_edges());
    }
    let k = (0..csr.n).map(|i| csr.seg(i).len()).max().unwrap_or(0).max(1);
    let mut idx = vec![e as u32; csr.n * k];
    let mut has = vec![0u8; csr.n];
    for i in 0..csr.n {
        for (s, ed) in csr.seg(i).enumerate() {
            idx[i * k + s] = ed as u32;
        }
        has[i] = u8::from(!csr.seg(i).is_empty());
    }
    let dev = messages.device();
    let pad = Tensor::full(f32::NEG_INFINITY, (1, h), dev)?.to_dtype(messages.dtype())?;
    let ext = Tensor::cat(&[messages, &pad], 0)?;
    let idx = Tensor::from_vec(idx, csr.n * k, dev)?;
    let m = ext.index_select(&idx, 0)?.reshape((csr.n, k, h))?.max(1)?;
    let has = Tensor::from_vec(has, (csr.n, 1), dev)?.broadcast_as((csr.n, h))?;
    has.where_cond(&m, &m.zeros_like()?)
}

/// The max and its argmax over the message rows of `m` [E, H].
fn max_and_argmax<T: Elem>(csr: &Csr, m: &[T], h: usize) -> (Vec<T>, Vec<u32>) {
    segment_max_rows(csr, h, move |e| m[e * h..(e + 1) * h].iter().copied(), None)
}

struct SegmentMax(Arc<Csr>);

fn forward<T: Elem>(csr: &Csr, s: &CpuStorage, l: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
    let (out, _) = max_and_argmax(csr, data::<T>(s, l, "segment-max")?, h);
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for SegmentMax {
    fn name(&self) -> &'static str {
        "segment-max"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (e, h) = dims2(l, self.name(), "messages")?;
        if e != self.0.n_edges() {
            bail!("segment-max: {e} messages for a graph with {} edges", self.0.n_edges());
        }
        let out = dispatch!(self.name(), s, forward(&self.0, s, l, h))?;
        Ok((out, Shape::from((self.0.n, h))))
    }
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(&grad.contiguous()?, &SegmentMaxBwd(self.0.clone()))?))
    }
}

/// ∂messages from (messages, ∂out): the output gradient at each (target, channel)'s first
/// maximal edge, recomputed from the messages.
struct SegmentMaxBwd(Arc<Csr>);

fn backward<T: Elem>(
    csr: &Csr,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    h: usize,
) -> candle_core::Result<CpuStorage> {
    let m = data::<T>(s1, l1, "segment-max-bwd")?;
    let g = data::<T>(s2, l2, "segment-max-bwd")?;
    let (_, arg) = max_and_argmax(csr, m, h);
    Ok(T::to_cpu_storage_owned(scatter_to_argmax(g, &arg, csr, h)))
}

impl CustomOp2 for SegmentMaxBwd {
    fn name(&self) -> &'static str {
        "segment-max-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (e, h) = dims2(l1, self.name(), "messages")?;
        let out = dispatch!(self.name(), s1, backward(&self.0, s1, l1, s2, l2, h))?;
        Ok((out, Shape::from((e, h))))
    }
}
