//! Layers of the NeuroMorph networks (spec §2.2–2.4): `Linear` with PyTorch's default init,
//! `ResnetBlockFC`, `EdgeConv` (max aggregation) and `ResnetECPos`.
//!
//! Every EdgeConv has two evaluations that agree up to float summation order:
//! - **reference** (`forward_reference`): the official computation — the full ResnetBlockFC on
//!   every (deduplicated) message [x_i, x_j − x_i], then a segment max.
//! - **fast** (`forward`): the exact algebraic savings of spec §8.2–8.4 — the linear parts that
//!   depend on one endpoint only are evaluated per vertex, the 128 broadcast copies of the pooled
//!   channel are collapsed to one column, EC0's edge term of the interpolator is shared by all
//!   time frames, and the edge stages run as fused kernels ([`super::ops`]).

use std::sync::Arc;

use candle_core::{Device, Tensor, D};
use candle_nn::{Init, VarBuilder};

use super::error::{ModelError, Result};
use super::graph::{Csr, MeshGraph};
use super::ops::{self, packed_edge_weights, Collapse};

/// A graph on a device: the CSR for the kernels and the per-edge index tensors for gathers.
#[derive(Debug, Clone)]
pub struct GraphTensors {
    /// The graph in CSR form (incoming edges per target vertex), for the fused kernels.
    pub csr: Arc<Csr>,
    /// Source vertex per edge, [E] u32.
    pub src: Tensor,
    /// Target vertex per edge, [E] u32.
    pub dst: Tensor,
}

impl GraphTensors {
    /// Builds the CSR of `g` and its edge index tensors on `device`.
    pub fn new(g: &MeshGraph, device: &Device) -> Result<Self> {
        let csr = Csr::new(g);
        let src = Tensor::from_slice(&csr.src, csr.src.len(), device)?;
        let dst = Tensor::from_slice(&csr.dst, csr.dst.len(), device)?;
        Ok(Self { csr: Arc::new(csr), src, dst })
    }

    /// Number of vertices.
    pub fn n(&self) -> usize {
        self.csr.n
    }
}

/// `y = x Wᵀ + b` with PyTorch's default init W, b ~ U(−1/√in, 1/√in) (spec §2.6).
/// Parameters `{prefix}.weight` [out, in] and `{prefix}.bias` [out].
#[derive(Debug, Clone)]
pub struct Linear {
    /// Weight W, [out, in].
    pub weight: Tensor,
    /// Bias b, [out]; `None` for a layer without bias.
    pub bias: Option<Tensor>,
}

impl Linear {
    /// An `in_dim → out_dim` layer with PyTorch's default init, its parameters under `vb`.
    pub fn new(in_dim: usize, out_dim: usize, bias: bool, vb: VarBuilder) -> Result<Self> {
        Self::with_weight_init(in_dim, out_dim, bias, None, vb)
    }

    /// As `new`, with an explicit weight init (e.g. zeros); the bias keeps the default.
    pub fn with_weight_init(
        in_dim: usize,
        out_dim: usize,
        bias: bool,
        w_init: Option<Init>,
        vb: VarBuilder,
    ) -> Result<Self> {
        let k = 1.0 / (in_dim as f64).sqrt();
        let uni = Init::Uniform { lo: -k, up: k };
        let weight = vb.get_with_hints((out_dim, in_dim), "weight", w_init.unwrap_or(uni))?;
        let bias = if bias { Some(vb.get_with_hints(out_dim, "bias", uni)?) } else { None };
        Ok(Self { weight, bias })
    }

    /// `x`: [N, in] → [N, out] (bias by the fused [`ops::add_bias`]).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let y = x.matmul(&self.weight.t()?)?;
        Ok(match &self.bias {
            Some(b) => ops::add_bias(&y, b)?,
            None => y,
        })
    }

    /// As [`Self::forward`] with candle's broadcast add (the reference path).
    pub fn forward_reference(&self, x: &Tensor) -> Result<Tensor> {
        let y = x.matmul(&self.weight.t()?)?;
        Ok(match &self.bias {
            Some(b) => y.broadcast_add(b)?,
            None => y,
        })
    }
}

/// ResnetBlockFC(C_in → H), spec §2.2: a = W₀ relu(x) + b₀, δ = W₁ relu(a) + b₁, out = W_s x + δ
/// (W_s without bias, on the un-activated x). Parameters `fc_0`, `fc_1`, `shortcut`.
#[derive(Debug, Clone)]
pub struct ResnetBlockFC {
    /// W₀, b₀: C_in → H.
    pub fc_0: Linear,
    /// W₁, b₁: H → H.
    pub fc_1: Linear,
    /// W_s (no bias): C_in → H.
    pub shortcut: Linear,
    /// Input width C_in.
    pub c_in: usize,
    /// Hidden and output width H.
    pub h: usize,
}

impl ResnetBlockFC {
    /// `zero_init_fc1`: the ONet intent (W₁ = 0); the official code overwrites it (spec §2.3).
    pub fn new(c_in: usize, h: usize, zero_init_fc1: bool, vb: VarBuilder) -> Result<Self> {
        let fc_0 = Linear::new(c_in, h, true, vb.pp("fc_0"))?;
        let fc_1 = Linear::with_weight_init(h, h, true, zero_init_fc1.then_some(Init::Const(0.0)), vb.pp("fc_1"))?;
        let shortcut = Linear::new(c_in, h, false, vb.pp("shortcut"))?;
        Ok(Self { fc_0, fc_1, shortcut, c_in, h })
    }

    /// `x`: [N, C_in] → [N, H] (candle ops only: the reference).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let a = self.fc_0.forward_reference(&x.relu()?)?;
        let d = self.fc_1.forward_reference(&a.relu()?)?;
        Ok((self.shortcut.forward_reference(x)? + d)?)
    }
}

/// The fused op's weight operands of one EdgeConv: W_p = [W_A; W_B; W₀ᵃ; W₀ᵇ] [4H, C′] and
/// [W₁; b₀; b₁] [H + 2, H].
struct FusedWeights {
    wp: Tensor,
    w1b: Tensor,
}

/// EdgeConv with max aggregation (PyG, spec §2.3): x′_i = max_{j→i} nn([x_i, x_j − x_i]); a
/// vertex without incoming edges gets 0. Parameters under `nn.`.
#[derive(Debug, Clone)]
pub struct EdgeConv {
    /// The edge MLP applied to [x_i, x_j − x_i].
    pub nn: ResnetBlockFC,
}

impl EdgeConv {
    /// `c_in` is the message width (twice the vertex feature width).
    pub fn new(c_in: usize, h: usize, zero_init_fc1: bool, vb: VarBuilder) -> Result<Self> {
        Ok(Self { nn: ResnetBlockFC::new(c_in, h, zero_init_fc1, vb.pp("nn"))? })
    }

    /// Reference evaluation. `x`: [N, C_in/2] → [N, H].
    pub fn forward_reference(&self, x: &Tensor, g: &GraphTensors) -> Result<Tensor> {
        let xi = x.index_select(&g.dst, 0)?;
        let xj = x.index_select(&g.src, 0)?;
        let msg = Tensor::cat(&[&xi, &(xj - &xi)?], 1)?;
        let m = self.nn.forward(&msg)?;
        Ok(ops::segment_max(&m, &g.csr)?)
    }

    fn fused_weights(&self, collapse: Option<Collapse>) -> Result<FusedWeights> {
        let bias =
            |l: &Linear| l.bias.clone().ok_or_else(|| ModelError::Input("ResnetBlockFC linear without bias".into()));
        let wp = packed_edge_weights(&self.nn.fc_0.weight, &self.nn.shortcut.weight, collapse)?;
        let (b0, b1) = (bias(&self.nn.fc_0)?, bias(&self.nn.fc_1)?);
        let w1b = Tensor::cat(&[self.nn.fc_1.weight.clone(), b0.unsqueeze(0)?, b1.unsqueeze(0)?], 0)?;
        Ok(FusedWeights { wp, w1b })
    }

    /// Fast evaluation on (possibly collapsed) inputs as one fused autograd node
    /// ([`ops::fused_edge_conv`]). `x`: [N, C′] on graph `g` → [N, H]. `shared`: the single-frame
    /// graph and frame count when relu(x_j − x_i) is the same in all frames (then taken from the
    /// first frame's rows).
    fn forward_fused(
        &self,
        x: &Tensor,
        w: &FusedWeights,
        g: &GraphTensors,
        shared: Option<(&GraphTensors, usize)>,
    ) -> Result<Tensor> {
        let shared = shared.map(|(b, t)| (b.csr.clone(), t));
        Ok(ops::fused_edge_conv(x, &w.wp, &w.w1b, &g.csr, shared)?)
    }
}

/// ResnetECPos (spec §2.4): fc_pos (d → 2H), EC0 (4H → H), EC1–4 on [h, pool(h)·1ᵀ, p]
/// (4H + 2d → H), fc_c(relu(h₅)) (H → c). Parameters `fc_pos`, `block_0..4`, `fc_c`.
///
/// Pooling: per-vertex max over the H channels (the official code) or, with `global_pool`, the
/// max over the vertices of each frame (the paper).
#[derive(Debug, Clone)]
pub struct ResnetECPos {
    /// Input layer d → 2H.
    pub fc_pos: Linear,
    /// The [`N_BLOCKS`] EdgeConvs, EC0 first.
    pub blocks: Vec<EdgeConv>,
    /// Output layer H → c.
    pub fc_c: Linear,
    /// Input width d (coordinates and their features).
    pub d: usize,
    /// Output width c.
    pub c: usize,
    /// Hidden width H.
    pub h: usize,
    /// Max over the vertices of each frame (the paper) instead of over the channels (the official code).
    pub global_pool: bool,
}

/// Number of EdgeConv blocks.
pub const N_BLOCKS: usize = 5;

impl ResnetECPos {
    /// The network d → c with hidden width H, parameters under `vb`; `zero_init_fc1` zeroes every
    /// block's W₁ (see [`ResnetBlockFC::new`]).
    pub fn new(d: usize, c: usize, h: usize, global_pool: bool, zero_init_fc1: bool, vb: VarBuilder) -> Result<Self> {
        let fc_pos = Linear::new(d, 2 * h, true, vb.pp("fc_pos"))?;
        let mut blocks = Vec::with_capacity(N_BLOCKS);
        blocks.push(EdgeConv::new(4 * h, h, zero_init_fc1, vb.pp("block_0"))?);
        for k in 1..N_BLOCKS {
            blocks.push(EdgeConv::new(4 * h + 2 * d, h, zero_init_fc1, vb.pp(format!("block_{k}")))?);
        }
        let fc_c = Linear::new(h, c, true, vb.pp("fc_c"))?;
        Ok(Self { fc_pos, blocks, fc_c, d, c, h, global_pool })
    }

    fn check(&self, p: &Tensor, g: &GraphTensors, frames: usize) -> Result<()> {
        let (n, d) = p.dims2()?;
        if d != self.d || n != g.n() || frames == 0 || n % frames != 0 {
            return Err(ModelError::Input(format!(
                "ResnetECPos expects [{} vertices, {}] input on its graph ({frames} frames), got [{n}, {d}]",
                g.n(),
                self.d
            )));
        }
        Ok(())
    }

    /// Pooled channel, full width [N, H] (both modes) — for the reference path and global pooling.
    fn pooled_full(&self, h: &Tensor, frames: usize) -> Result<Tensor> {
        let (n, hd) = h.dims2()?;
        if self.global_pool {
            let per = n / frames;
            let m = h.reshape((frames, per, hd))?.max_keepdim(1)?;
            Ok(m.broadcast_as((frames, per, hd))?.reshape((n, hd))?)
        } else {
            Ok(h.max_keepdim(D::Minus1)?.broadcast_as((n, hd))?.contiguous()?)
        }
    }

    /// Reference evaluation (full ResnetBlockFC per message). `p`: [N, d] with N = frames·n on
    /// the `frames`-fold replicated graph `g`; returns [N, c].
    pub fn forward_reference(&self, p: &Tensor, g: &GraphTensors, frames: usize) -> Result<Tensor> {
        self.check(p, g, frames)?;
        let mut h = self.blocks[0].forward_reference(&self.fc_pos.forward_reference(p)?, g)?;
        for blk in &self.blocks[1..] {
            let x = Tensor::cat(&[&h, &self.pooled_full(&h, frames)?, p], 1)?;
            h = blk.forward_reference(&x, g)?;
        }
        self.fc_c.forward_reference(&h.relu()?)
    }

    /// Fast evaluation, equal to [`Self::forward_reference`] up to float summation order.
    /// `p`: [N, d], N = frames·n, on the replicated graph `g`; `base` is the single-frame graph
    /// (the same as `g` when frames = 1). The relu(Δh₀) edge term of EC0 depends on Δp only; when
    /// the frames differ only in the last input column (the interpolator's t, which cancels in Δp)
    /// pass `time_invariant_edges = true` to compute it once.
    pub fn forward(
        &self,
        p: &Tensor,
        g: &GraphTensors,
        base: &GraphTensors,
        frames: usize,
        time_invariant_edges: bool,
    ) -> Result<Tensor> {
        self.check(p, g, frames)?;
        let h0 = self.fc_pos.forward(p)?;
        let w0 = self.blocks[0].fused_weights(None)?;
        let shared = (time_invariant_edges && frames > 1).then_some((base, frames));
        let mut h = self.blocks[0].forward_fused(&h0, &w0, g, shared)?;
        for blk in &self.blocks[1..] {
            let (x, w) = if self.global_pool {
                (Tensor::cat(&[&h, &self.pooled_full(&h, frames)?, p], 1)?, blk.fused_weights(None)?)
            } else {
                (ops::vertex_max_concat(&h, p)?, blk.fused_weights(Some(Collapse { h: self.h, d: self.d }))?)
            };
            h = blk.forward_fused(&x, &w, g, None)?;
        }
        self.fc_c.forward(&ops::relu_parallel(&h)?)
    }
}

impl ResnetECPos {
    /// Multiply-add count ×2 (FLOP) of the GEMMs of one fast forward pass on `frames` copies of
    /// a graph with `n` vertices and `e` directed edges (backward ≈ 2× this). The kernels'
    /// element-wise work (O((n + e)·H) per block) is not counted.
    pub fn forward_flops(&self, n: usize, e: usize, frames: usize, time_invariant_edges: bool) -> f64 {
        let (h, d, c) = (self.h as f64, self.d as f64, self.c as f64);
        let (nt, et, e1) = ((n * frames) as f64, (e * frames) as f64, e as f64);
        let cp = if self.global_pool { 2.0 * h + d } else { h + 1.0 + d };
        let ec0_edge = if time_invariant_edges { e1 } else { et } * 2.0 * h * h + et * h * h;
        let ec0 = nt * 2.0 * h * 3.0 * h + ec0_edge;
        let eck = nt * cp * 3.0 * h + et * (cp * h + h * h);
        2.0 * (nt * d * 2.0 * h + ec0 + (N_BLOCKS - 1) as f64 * eck + nt * h * c)
    }

    /// FLOP the backward actually runs: [`Self::backward_flops`], except that the EdgeConv whose
    /// edge term all frames share (EC0 with `time_invariant_edges` and several frames, which runs
    /// untiled) does the max's backward as two dense GEMMs over the edges (∂Hd = ∂Q W₁ and
    /// ∂W₁ = ∂Qᵀ Hd, 2·E·H² each, ∂Q zero off the argmax) instead of the sparse 2·n·H² pair of
    /// the tiled EdgeConvs.
    pub fn backward_flops_executed(&self, n: usize, e: usize, frames: usize, time_invariant_edges: bool) -> f64 {
        let (h, nt, et) = (self.h as f64, (n * frames) as f64, (e * frames) as f64);
        let dense_blocks = if time_invariant_edges && frames > 1 { 1.0 } else { 0.0 };
        self.backward_flops(n, e, frames, time_invariant_edges) + 4.0 * dense_blocks * (et - nt) * h * h
    }

    /// FLOP of the GEMM-like work of the matching backward pass (parameter and input
    /// gradients): two products per forward GEMM, except the last message map, whose sparse
    /// argmax backward costs 2·n·H² multiply-adds instead of 2·E·H².
    pub fn backward_flops(&self, n: usize, e: usize, frames: usize, time_invariant_edges: bool) -> f64 {
        let (h, d, c) = (self.h as f64, self.d as f64, self.c as f64);
        let (nt, et, e1) = ((n * frames) as f64, (e * frames) as f64, e as f64);
        let cp = if self.global_pool { 2.0 * h + d } else { h + 1.0 + d };
        let ec0_edge = if time_invariant_edges { e1 } else { et } * 2.0 * h * h;
        let ec0 = nt * 2.0 * h * 3.0 * h + ec0_edge;
        let eck = nt * cp * 3.0 * h + et * cp * h;
        let sparse = N_BLOCKS as f64 * nt * h * h;
        2.0 * 2.0 * (nt * d * 2.0 * h + ec0 + (N_BLOCKS - 1) as f64 * eck + nt * h * c + sparse)
    }
}
