//! D_e = relu(x_src − x_dst) for every edge, one pass; backward scatters ± to both endpoints
//! (by source through the transposed CSR, by target through the CSR: no write conflicts).

use std::sync::Arc;

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};
use rayon::prelude::*;

use crate::model::graph::Csr;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::{relu, Elem};

/// relu(x_src − x_dst) for every edge. `x`: [n, C]; returns [E, C] in CSR edge order.
pub fn gather_diff_relu(x: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    x.contiguous()?.apply_op1(GatherDiffRelu(csr.clone()))
}

/// Backward of [`gather_diff_relu`] from its result D [E, C] and ∂D: ∂x [n, C] (no autograd).
pub fn gather_diff_relu_bwd(d: &Tensor, grad: &Tensor, csr: &Arc<Csr>) -> candle_core::Result<Tensor> {
    d.contiguous()?.apply_op2_no_bwd(&grad.contiguous()?, &GatherDiffReluBwd(csr.clone()))
}

struct GatherDiffRelu(Arc<Csr>);

fn forward<T: Elem>(csr: &Csr, s: &CpuStorage, l: &Layout, c: usize) -> candle_core::Result<CpuStorage> {
    let x = data::<T>(s, l, "gather-diff-relu")?;
    let mut out = vec![T::ZERO; csr.n_edges() * c];
    out.par_chunks_mut(c).enumerate().for_each(|(e, row)| {
        let (j, i) = (csr.src[e] as usize, csr.dst[e] as usize);
        let (xj, xi) = (&x[j * c..(j + 1) * c], &x[i * c..(i + 1) * c]);
        for k in 0..c {
            row[k] = relu(xj[k] - xi[k]);
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp1 for GatherDiffRelu {
    fn name(&self) -> &'static str {
        "gather-diff-relu"
    }
    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (n, c) = dims2(l, self.name(), "x")?;
        if n != self.0.n {
            bail!("gather-diff-relu: {n} rows for a graph with {} vertices", self.0.n);
        }
        let out = dispatch!(self.name(), s, forward(&self.0, s, l, c))?;
        Ok((out, Shape::from((self.0.n_edges(), c))))
    }
    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad: &Tensor) -> candle_core::Result<Option<Tensor>> {
        Ok(Some(gather_diff_relu_bwd(res, grad, &self.0)?))
    }
}

/// ∂x from (D, ∂D): Σ over v's outgoing edges of ∂D ∘ 1[D > 0], minus the same over its
/// incoming edges.
struct GatherDiffReluBwd(Arc<Csr>);

fn backward<T: Elem>(
    csr: &Csr,
    s1: &CpuStorage,
    l1: &Layout,
    s2: &CpuStorage,
    l2: &Layout,
    c: usize,
) -> candle_core::Result<CpuStorage> {
    let d = data::<T>(s1, l1, "gather-diff-relu-bwd")?;
    let g = data::<T>(s2, l2, "gather-diff-relu-bwd")?;
    let mut out = vec![T::ZERO; csr.n * c];
    out.par_chunks_mut(c).enumerate().for_each(|(v, row)| {
        for k in csr.src_offsets[v] as usize..csr.src_offsets[v + 1] as usize {
            let e = csr.src_edges[k] as usize;
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                *o += if dv > T::ZERO { gv } else { T::ZERO };
            }
        }
        for e in csr.seg(v) {
            for (o, (&dv, &gv)) in row.iter_mut().zip(d[e * c..(e + 1) * c].iter().zip(&g[e * c..(e + 1) * c])) {
                *o -= if dv > T::ZERO { gv } else { T::ZERO };
            }
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for GatherDiffReluBwd {
    fn name(&self) -> &'static str {
        "gather-diff-relu-bwd"
    }
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (_, c) = dims2(l1, self.name(), "res")?;
        let out = dispatch!(self.name(), s1, backward(&self.0, s1, l1, s2, l2, c))?;
        Ok((out, Shape::from((self.0.n, c))))
    }
}
