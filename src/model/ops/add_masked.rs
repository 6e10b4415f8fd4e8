//! `acc + v ∘ 1[m > 0]` element-wise in parallel: the ReLU backward of a per-vertex product
//! folded into the accumulation of an input gradient (a backward helper, no autograd).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp3, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// `acc + v ∘ 1[m > 0]` element-wise (no autograd); all [N, C].
pub(crate) fn add_masked(acc: &Tensor, v: &Tensor, m: &Tensor) -> candle_core::Result<Tensor> {
    acc.contiguous()?.apply_op3_no_bwd(&v.contiguous()?, &m.contiguous()?, &AddMasked)
}

struct AddMasked;

fn forward<T: Elem>(ss: [(&CpuStorage, &Layout); 3]) -> candle_core::Result<CpuStorage> {
    let acc = data::<T>(ss[0].0, ss[0].1, "add-masked")?;
    let v = data::<T>(ss[1].0, ss[1].1, "add-masked")?;
    let m = data::<T>(ss[2].0, ss[2].1, "add-masked")?;
    let out: Vec<T> = acc
        .par_iter()
        .zip(v)
        .zip(m)
        .with_min_len(4096)
        .map(|((&a, &vv), &mv)| a + if mv > T::ZERO { vv } else { T::ZERO })
        .collect();
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp3 for AddMasked {
    fn name(&self) -> &'static str {
        "add-masked"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (r, c) = dims2(l1, self.name(), "acc")?;
        if dims2(l2, self.name(), "v")? != (r, c) || dims2(l3, self.name(), "m")? != (r, c) {
            bail!("add-masked: v {:?}, m {:?} for acc {r}×{c}", l2.shape().dims(), l3.shape().dims());
        }
        let out = dispatch!(self.name(), s1, forward([(s1, l1), (s2, l2), (s3, l3)]))?;
        Ok((out, Shape::from((r, c))))
    }
}
