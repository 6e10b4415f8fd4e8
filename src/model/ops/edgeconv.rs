//! The whole fast EdgeConv (spec §8.2–8.4) as one autograd node.
//!
//! Forward (outside the autograd graph: the vertex-sized products through `kernels::gemm`, the
//! edge work tile by tile in `kernels::edgeconv_tiled` — or, for Ψ's first EdgeConv whose edge
//! term all frames share, the whole-array ops [`super::gather_diff_relu`] and
//! [`super::edge_hidden`] and `kernels::segment_max`):
//! A = x(W_sᵃ − W_sᵇ)ᵀ + b₁, B = xW_sᵇᵀ, u = relu(x)W₀ᵃᵀ + b₀, D = relu(x_src − x_dst),
//! Hd = relu(D W₀ᵇᵀ + u_dst), out_i = A_i + max_{e→i}((Hd W₁ᵀ)_e + B_src). The backward is
//! written out by hand from x, relu(x), the saved Hd and the max's argmax (the tiles gather D
//! again; the shared-frame path saves it), the vertex products of the tiled path inside its tile
//! loop. One node instead of a dozen means the large [E, ·] intermediates never enter candle's
//! gradient store, whose per-node zero-fill and add dominated the backward.
//!
//! Parameters travel packed: `wp` = [W_sᵃ − W_sᵇ; W_sᵇ; W₀ᵃ; W₀ᵇ] ([4H, C′]) and
//! `w1b` = [W₁; b₀; b₁] ([H + 2, H]); `wp` is packed by a node of its own
//! ([`super::packed_edge_weights`]), `w1b` by a candle concatenation.

use std::sync::Arc;

use candle_core::{bail, CpuStorage, CustomOp3, Layout, Shape, Storage, Tensor};

use super::add_assign::add_assign;
use super::add_bias::add_bias;
use super::add_masked::add_masked;
use super::column_sum::column_sum;
use super::edge_hidden::{edge_hidden, edge_hidden_bwd};
use super::gather_diff_relu::{gather_diff_relu, gather_diff_relu_bwd};
use super::relu::relu_detached;
use crate::model::graph::Csr;
use crate::model::kernels::fill::par_copy;
use crate::model::kernels::segment_max::{self, Argmax};
use crate::model::kernels::split_k::matmul_tn;
use crate::model::kernels::{edgeconv_tiled, gemm};

/// Saved forward state (all detached).
struct Saved {
    /// relu(x) [N, C′].
    xr: Tensor,
    /// D = relu(x_src − x_dst) of the shared frame (the untiled path); the tiles gather it again
    /// from x in their backward instead.
    d: Option<Tensor>,
    hd: Tensor,
    arg: Argmax,
    out: Tensor,
}

struct FusedEdgeConv {
    csr: Arc<Csr>,
    /// Single-frame graph and frame count when D is shared by all frames (EC0 of Ψ).
    shared: Option<(Arc<Csr>, usize)>,
    saved: Saved,
}

/// The fast EdgeConv on graph `csr`. `x`: [N, C′]; `wp`: [4H, C′]; `w1b`: [H + 2, H]. With
/// `shared = Some((base, T))`, `csr` is the T-fold replication of `base` and the edge term D is
/// computed from the first `base.n` rows of `x` only (exact when Δx is the same in all frames).
/// Returns [N, H]. CPU only.
pub fn fused_edge_conv(
    x: &Tensor,
    wp: &Tensor,
    w1b: &Tensor,
    csr: &Arc<Csr>,
    shared: Option<(Arc<Csr>, usize)>,
) -> candle_core::Result<Tensor> {
    let h = w1b.dim(1)?;
    let (xd, wpd, w1bd) = (x.detach().contiguous()?, wp.detach(), w1b.detach());
    if wpd.dims2()? != (4 * h, xd.dim(1)?) || w1bd.dims2()? != (h + 2, h) {
        bail!("fused-edge-conv: x {:?}, wp {:?}, w1b {:?} do not fit", xd.dims(), wpd.dims(), w1bd.dims());
    }
    let (w1, b0, b1) = (w1bd.narrow(0, 0, h)?, w1bd.get(h)?, w1bd.get(h + 1)?);
    // A and B as two products: one [N, 2H] product would need its halves copied out, on one thread.
    let a = add_bias(&gemm::matmul(&xd, &wpd.narrow(0, 0, h)?.t()?)?, &b1)?.detach();
    let b = gemm::matmul(&xd, &wpd.narrow(0, h, h)?.t()?)?;
    let xr = relu_detached(&xd)?;
    let u = add_bias(&gemm::matmul(&xr, &wpd.narrow(0, 2 * h, h)?.t()?)?, &b0)?.detach();
    let w0b = wpd.narrow(0, 3 * h, h)?;
    let (d, hd, out, arg) = match &shared {
        // One frame per graph: the edge work runs tile by tile in cache.
        None => {
            let (hd, out, arg) = edgeconv_tiled::edge_forward(&xd, &w0b, &w1, &u, &a, &b, csr)?;
            (None, hd, out, arg)
        }
        Some((base, frames)) => {
            let d = gather_diff_relu(&xd.narrow(0, 0, base.n)?, base)?.detach();
            let p = gemm::matmul(&d, &w0b.t()?)?;
            let hd = edge_hidden(&p, &u, csr, *frames)?.detach();
            let q = gemm::matmul(&hd, &w1.t()?)?;
            let (out, arg) = segment_max::segment_max_plus_arg(&q, &b, &a, csr)?;
            (Some(d), hd, out, arg)
        }
    };
    x.contiguous()?.apply_op3(wp, w1b, FusedEdgeConv { csr: csr.clone(), shared, saved: Saved { xr, d, hd, arg, out } })
}

impl CustomOp3 for FusedEdgeConv {
    fn name(&self) -> &'static str {
        "fused-edge-conv"
    }

    fn cpu_fwd(
        &self,
        _: &CpuStorage,
        _: &Layout,
        _: &CpuStorage,
        _: &Layout,
        _: &CpuStorage,
        _: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        crate::model::kernels::portable::cpu_kernel(self.name())?;
        // The value was computed by the wrapper; this node only carries it into the graph.
        let out = &self.saved.out;
        let (g, l) = out.storage_and_layout();
        let s = match &*g {
            Storage::Cpu(s) => s,
            _ => bail!("fused-edge-conv: CPU only"),
        };
        let (a, z) = l
            .contiguous_offsets()
            .ok_or_else(|| candle_core::Error::Msg("fused-edge-conv: saved output not contiguous".into()))?;
        let copy = match s {
            CpuStorage::F32(v) => CpuStorage::F32(par_copy(&v[a..z])),
            CpuStorage::F64(v) => CpuStorage::F64(par_copy(&v[a..z])),
            _ => bail!("fused-edge-conv: f32 or f64 only"),
        };
        Ok((copy, out.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        wp: &Tensor,
        w1b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let s = &self.saved;
        let g = grad.detach().contiguous()?;
        let h = g.dim(1)?;
        let n = self.csr.n;
        let (xd, wpd, w1bd) = (x.detach(), wp.detach(), w1b.detach());
        let w1 = w1bd.narrow(0, 0, h)?;
        let w0b = wpd.narrow(0, 3 * h, h)?;
        let w0a = wpd.narrow(0, 2 * h, h)?;
        let (g_ab, g_w1, g_u, g_w0b, g_w0a, g_ws, g_x) = match &self.shared {
            // One frame per graph: the edge work runs tile by tile, as in the forward, through
            // D's backward to ∂x, with the vertex products of u, A and B on each tile's rows.
            None => {
                let g_ab = segment_max::segment_max_plus_arg_bwd_ab(&g, &s.arg, &self.csr)?;
                let [g_w1, g_u, g_w0b, g_w0a, g_ws, g_x] = edgeconv_tiled::edge_backward(
                    &g,
                    &g_ab,
                    &s.arg,
                    &xd,
                    &s.xr,
                    &s.hd,
                    &w1,
                    &w0b,
                    &w0a,
                    &wpd.narrow(0, 0, 2 * h)?,
                    &self.csr,
                )?;
                (g_ab, g_w1, g_u, g_w0b, g_w0a, g_ws, g_x)
            }
            Some((base, frames)) => {
                let d =
                    s.d.as_ref()
                        .ok_or_else(|| candle_core::Error::Msg("fused-edge-conv: shared D not saved".into()))?;
                // Max: the gradient goes to the forward's argmax edge; then the last linear map.
                let (g_q, g_ab) = segment_max::segment_max_plus_arg_bwd(&g, &s.arg, &self.csr)?;
                let g_hd = gemm::matmul(&g_q, &w1)?;
                let g_w1 = matmul_tn(&g_q, &s.hd)?;
                // relu(P + u_dst) with P shared by the frames: frame sum for P, segment sum for u.
                let (gpu, ep) = edge_hidden_bwd(&s.hd, &g_hd, &self.csr, *frames)?;
                let (g_p, g_u) = (gpu.narrow(0, 0, ep)?, gpu.narrow(0, ep, n)?);
                let g_w0b = matmul_tn(&g_p, d)?;
                let g_d = gemm::matmul(&g_p, &w0b)?;
                // D comes from the first frame's rows of x only.
                let gx0 = gather_diff_relu_bwd(d, &g_d, base)?;
                let c = gx0.dim(1)?;
                let zeros = Tensor::zeros((n - base.n, c), gx0.dtype(), gx0.device())?;
                let g_x = Tensor::cat(&[gx0, zeros], 0)?;
                // u = relu(x) W₀ᵃᵀ + b₀
                let g_w0a = matmul_tn(&g_u, &s.xr)?;
                let g_x = add_masked(&g_x, &gemm::matmul(&g_u, &w0a)?, &s.xr)?;
                // [A | B] = x [W_sᵃ − W_sᵇ; W_sᵇ]ᵀ (+ b₁ on A); g_x is this backward's own fresh
                // tensor: accumulated in place, in parallel.
                let g_ws = matmul_tn(&g_ab, &xd)?;
                add_assign(&g_x, &gemm::matmul(&g_ab, &wpd.narrow(0, 0, 2 * h)?)?)?;
                (g_ab, g_w1, g_u, g_w0b, g_w0a, g_ws, g_x)
            }
        };
        let g_b0 = column_sum(&g_u)?;
        let g_b1 = column_sum(&g_ab)?.narrow(0, 0, h)?;
        let g_wp = Tensor::cat(&[g_ws, g_w0a, g_w0b], 0)?;
        let g_w1b = Tensor::cat(&[g_w1, g_b0.unsqueeze(0)?, g_b1.unsqueeze(0)?], 0)?;
        Ok((Some(g_x), Some(g_wp), Some(g_w1b)))
    }
}
