//! Training losses (spec §4): ARAP path energy (with a batched 3×3 SVD custom op), alignment,
//! geodesic, and their combination into the logged terms.

pub mod align;
pub mod arap;
pub mod geodesic;
pub mod svd3;

use candle_core::{DType, Tensor};

pub use align::{align_loss, N_NORMALIZE};
pub use arap::{arap_energies, arap_energy, arap_path_energies, arap_path_loss, arap_rotations, ArapGraph};
pub use geodesic::{geodesic_loss, geodesic_loss_plain};
pub use svd3::{polar_rotation, polar_rotation_grad, polar_rotations, svd3, Svd3};

/// Official weight λ_geo of the geodesic loss while it is on (spec §4.4, §5).
pub const LAMBDA_GEO: f64 = 50.0;

/// Errors of the loss functions: wrong shapes, bad vertex indices, or a tensor-library failure.
#[derive(Debug, thiserror::Error)]
pub enum LossError {
    /// A tensor argument has the wrong shape.
    #[error("{what}: expected shape {expected}, got {got:?}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// The expected shape, in words.
        expected: String,
        /// The shape passed.
        got: Vec<usize>,
    },
    /// A vertex pair refers to a vertex that does not exist.
    #[error("vertex pair {pair}: index {index} out of range for {n_vertices} vertices")]
    VertexIndex {
        /// Position of the pair in the input list.
        pair: usize,
        /// The offending index.
        index: usize,
        /// Number of vertices of the shape.
        n_vertices: usize,
    },
    /// The tensor library failed.
    #[error(transparent)]
    Candle(#[from] candle_core::Error),
}

/// The terms of the NeuroMorph training loss (spec §4.5), each a scalar tensor on the graph.
#[derive(Debug, Clone)]
pub struct LossTerms {
    /// ℓ = ℓ_arap + ℓ_align + ℓ_geo (what is back-propagated).
    pub total: Tensor,
    /// ℓ_arap, summed directly over the 2T energies.
    pub arap: Tensor,
    /// ℓ_align.
    pub align: Tensor,
    /// ℓ_geo (an exact 0 when λ_geo = 0 or no distances are given).
    pub geo: Tensor,
}

impl LossTerms {
    /// Combines the terms; `geo = None` stands for a switched-off geodesic loss.
    pub fn new(arap: Tensor, align: Tensor, geo: Option<Tensor>) -> Result<Self, LossError> {
        let geo = match geo {
            Some(g) => g,
            None => Tensor::zeros((), arap.dtype(), arap.device())?,
        };
        let total = ((&arap + &align)? + &geo)?;
        Ok(LossTerms { total, arap, align, geo })
    }

    /// The official logged components [ℓ − ℓ_align − ℓ_geo, ℓ_align, ℓ_geo] (labels "arap", "reg",
    /// "geo"), the subtraction done in the tensors' dtype as the official code does (so the first
    /// entry carries the same float32 cancellation; [`LossTerms::arap`] is the exact sum).
    pub fn logged(&self) -> Result<[f64; 3], LossError> {
        let arap_part = ((&self.total - &self.align)? - &self.geo)?;
        let f = |t: &Tensor| -> Result<f64, LossError> { Ok(t.to_dtype(DType::F64)?.to_scalar::<f64>()?) };
        Ok([f(&arap_part)?, f(&self.align)?, f(&self.geo)?])
    }
}

/// Labels of [`LossTerms::logged`], as the official training log prints them.
pub const LOGGED_LABELS: [&str; 3] = ["arap", "reg", "geo"];

/// Everything the NeuroMorph loss of one pair needs (spec §4).
#[derive(Debug, Clone, Copy)]
pub struct LossInputs<'a> {
    /// X [n,3].
    pub x: &'a Tensor,
    /// Y [m,3].
    pub y: &'a Tensor,
    /// Predicted frames X(t_k), k = 1…T, [T,n,3]; the last one is X(1).
    pub frames: &'a Tensor,
    /// ΠY [n,3].
    pub pi_y: &'a Tensor,
    /// Π [n,m] (only read by the geodesic loss).
    pub pi: &'a Tensor,
    /// Π_inv [m,n].
    pub pi_inv: &'a Tensor,
    /// X's ARAP graph.
    pub graph: &'a ArapGraph,
    /// (D_X [n,n], D_Y [m,m]) geodesic distances, if loaded.
    pub distances: Option<(&'a Tensor, &'a Tensor)>,
}

/// Loss weights (spec §4.3–4.4, §5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossConfig {
    /// n_normalize of the alignment loss (official 201).
    pub n_normalize: f64,
    /// λ_geo (50 for num_timesteps = 0, then 0).
    pub lambda_geo: f64,
    /// λ_arap (official 1): the weight of the ARAP path loss.
    pub lambda_arap: f64,
}

impl Default for LossConfig {
    fn default() -> Self {
        LossConfig { n_normalize: N_NORMALIZE, lambda_geo: LAMBDA_GEO, lambda_arap: 1.0 }
    }
}

/// The full NeuroMorph loss of one pair: ℓ_arap (spec §4.2) + ℓ_align (§4.3) + ℓ_geo (§4.4, only
/// while λ_geo ≠ 0 and distances are given).
pub fn neuromorph_loss(inp: &LossInputs<'_>, cfg: &LossConfig) -> Result<LossTerms, LossError> {
    let t = inp.frames.dims().first().copied().unwrap_or(0);
    if t == 0 {
        return Err(LossError::Shape {
            what: "frames",
            expected: "[T ≥ 1, n, 3]".into(),
            got: inp.frames.dims().to_vec(),
        });
    }
    let arap = arap_path_loss(inp.x, inp.frames, inp.graph)?;
    // Exactly the official graph at λ_arap = 1 (no multiplication, the same bytes).
    let arap = if cfg.lambda_arap == 1.0 { arap } else { (arap * cfg.lambda_arap)? };
    let x_t = inp.frames.get(t - 1)?;
    let align = align_loss(inp.pi_y, &x_t, inp.y, inp.pi_inv, cfg.n_normalize)?;
    let geo = match inp.distances {
        Some((d_x, d_y)) if cfg.lambda_geo != 0.0 => Some(geodesic_loss(inp.pi, d_y, d_x, cfg.lambda_geo)?),
        _ => None,
    };
    LossTerms::new(arap, align, geo)
}
