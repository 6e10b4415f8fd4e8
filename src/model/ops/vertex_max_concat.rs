//! The input of ResnetECPos's blocks 1–4 under the code's per-vertex pooling (spec §2.4):
//! x = [h, max_c h, p] as one autograd node.
//!
//! Written as candle ops it is a max_keepdim, a three-way concatenation and, in the backward, the
//! concatenation's three narrows plus the max's eq → to_dtype → mul → add: half a dozen
//! single-threaded passes over [N, H] per block, each with its own zero-filled gradient buffer,
//! while the rayon threads wait (benches/README.md). Here the forward is one parallel pass and
//! the backward another.
//!
//! The max's gradient goes to the first maximal channel of the row, as PyTorch's `max(dim)`
//! returns one index (candle's own max backward sends it to every tied channel).

use candle_core::{backend::BackendStorage, bail, CpuStorage, CustomOp2, Layout, Shape, Tensor};

use crate::model::kernels::fill::filled;
use crate::model::kernels::storage::{data, dims2, dispatch};
use crate::model::kernels::Elem;

/// Rows per parallel work item: ≈ 35 KB of output at H = 128.
const ROWS: usize = 64;

/// [h, max over the channels of h, p] per row. `h`: [N, H] (H ≥ 1), `p`: [N, d] → [N, H + 1 + d].
/// Differentiable in both inputs. Off the CPU, the same from candle ops.
pub fn vertex_max_concat(h: &Tensor, p: &Tensor) -> candle_core::Result<Tensor> {
    if !crate::model::kernels::portable::kernels_serve(h.device()) {
        let m = h.max_keepdim(1)?;
        return Tensor::cat(&[h, &m, p], 1);
    }
    h.contiguous()?.apply_op2(&p.contiguous()?, VertexMaxConcat)
}

struct VertexMaxConcat;

/// Index of the first maximal element of a non-empty row.
#[inline]
fn first_max<T: Elem>(row: &[T]) -> usize {
    let mut best = 0;
    for (k, &v) in row.iter().enumerate().skip(1) {
        if v > row[best] {
            best = k;
        }
    }
    best
}

fn forward<T: Elem>(
    sh: &CpuStorage,
    lh: &Layout,
    sp: &CpuStorage,
    lp: &Layout,
    h: usize,
    d: usize,
) -> candle_core::Result<CpuStorage> {
    let (hv, pv) = (data::<T>(sh, lh, "vertex-max-concat")?, data::<T>(sp, lp, "vertex-max-concat")?);
    let w = h + 1 + d;
    let n = hv.len() / h;
    let out = filled(n * w, ROWS * w, |span, out| {
        for i in span.start / w..span.end / w {
            let hr = &hv[i * h..(i + 1) * h];
            out.extend(hr.iter().copied());
            out.push(hr[first_max(hr)]);
            out.extend(pv[i * d..(i + 1) * d].iter().copied());
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for VertexMaxConcat {
    fn name(&self) -> &'static str {
        "vertex-max-concat"
    }

    fn cpu_fwd(
        &self,
        sh: &CpuStorage,
        lh: &Layout,
        sp: &CpuStorage,
        lp: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (n, h) = dims2(lh, self.name(), "h")?;
        let (np, d) = dims2(lp, self.name(), "p")?;
        if np != n || h == 0 {
            bail!(
                "vertex-max-concat: h {:?} and p {:?} need the same rows and h ≥ 1 column",
                lh.shape().dims(),
                lp.shape().dims()
            );
        }
        let out = dispatch!(self.name(), sh, forward(sh, lh, sp, lp, h, d))?;
        Ok((out, Shape::from((n, h + 1 + d))))
    }

    fn bwd(
        &self,
        h: &Tensor,
        p: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let gh = h.detach().apply_op2_no_bwd(&grad.detach().contiguous()?, &HeadGrad)?;
        let (hw, d) = (h.dim(1)?, p.dim(1)?);
        let gp = grad.detach().narrow(1, hw + 1, d)?.contiguous()?;
        Ok((Some(gh), Some(gp)))
    }
}

/// ∂h from h [N, H] and ∂x [N, H + 1 + d]: ∂x's first H columns, plus its pooled column at each
/// row's first maximal channel.
struct HeadGrad;

fn head_grad<T: Elem>(
    sh: &CpuStorage,
    lh: &Layout,
    sg: &CpuStorage,
    lg: &Layout,
    h: usize,
    w: usize,
) -> candle_core::Result<CpuStorage> {
    let (hv, gv) = (data::<T>(sh, lh, "vertex-max-concat-bwd")?, data::<T>(sg, lg, "vertex-max-concat-bwd")?);
    let n = hv.len() / h;
    let out = filled(n * h, ROWS * h, |span, out| {
        for i in span.start / h..span.end / h {
            let (hr, gr) = (&hv[i * h..(i + 1) * h], &gv[i * w..(i + 1) * w]);
            let c = first_max(hr);
            out.extend(gr[..h].iter().enumerate().map(|(j, &g)| if j == c { g + gr[h] } else { g }));
        }
    });
    Ok(T::to_cpu_storage_owned(out))
}

impl CustomOp2 for HeadGrad {
    fn name(&self) -> &'static str {
        "vertex-max-concat-bwd"
    }

    fn cpu_fwd(
        &self,
        sh: &CpuStorage,
        lh: &Layout,
        sg: &CpuStorage,
        lg: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        let (n, h) = dims2(lh, self.name(), "h")?;
        let (ng, w) = dims2(lg, self.name(), "grad")?;
        if ng != n || w <= h {
            bail!("vertex-max-concat-bwd: grad {:?} does not fit h {:?}", lg.shape().dims(), lh.shape().dims());
        }
        let out = dispatch!(self.name(), sh, head_grad(sh, lh, sg, lg, h, w))?;
        Ok((out, Shape::from((n, h))))
    }
}
