//! Σ over the rows of [N, H], in one row-major pass: partial sums of 256-row blocks in parallel,
//! added in block order (the same result for any thread count).

use candle_core::{backend::BackendStorage, CpuStorage, CustomOp1, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Σ over rows: [N, H] → [H] (no autograd).
pub(crate) fn column_sum(x: &Tensor) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1_no_bwd(&ColumnSum)
}

struct ColumnSum;

fn forward<T: Elem>(s: &CpuStorage, l: &Layout, h: usize) -> candle_core::Result<CpuStorage> {
    let g = data::<T>(s, l, "column-sum")?;
    let parts: Vec<Vec<T>> = g
        .par_chunks(h * 256)
        .map(|rows| {
            let mut acc = vec![T::ZERO; h];
            for row in rows.chunks(h) {
                for (a, &v) in acc.iter_mut().zip(row) {
                    *a += v;
                }
            }
            acc
        })
        .collect();
    let mut out = vec![T::ZERO; h];
    for p in parts {
        for (o, v) in out.iter_mut().zip(p) {
            *o += v;
        }
    }
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for ColumnSum {
    fn name(&self) -> &'static str {
        "column-sum"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (_, h) = dims2(l, self.name(), "x")?;
        let out = dispatch!(self.name(), s, forward(s, l, h))?;
        Ok((out, Shape::from(h)))
    }
}
