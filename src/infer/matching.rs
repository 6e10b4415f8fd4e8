//! Soft and hard correspondences of a pair (spec §6 item 4, §9.9).

use std::io::Write;
use std::path::Path;

use candle_core::{Device, Tensor, D};
use serde::{Deserialize, Serialize};

use crate::model::{matcher, NeuroMorph, ShapeInput};

use super::error::{InferError, Result};
use super::prepare::PreparedShape;

/// Which hard Y → X assignment to use.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Assignment {
    /// The official `assignmentinv`: for every Y vertex, the column argmax of the row-softmaxed Π.
    #[default]
    Official,
    /// The row argmax of Π_inv (column-softmaxed scores).
    PiInv,
}

/// Network outputs of one pair on the sub-meshes.
#[derive(Debug, Clone)]
pub struct PairPrediction {
    /// X as network input.
    pub x: ShapeInput,
    /// ΠY [n, 3] (the interpolator's target).
    pub pi_y: Tensor,
    /// `(n)` argmax_j Π_ij: X-sub vertex → Y-sub vertex (official `assignment`).
    pub x_to_y: Vec<u32>,
    /// `(m)` argmax_i Π_ij: Y-sub vertex → X-sub vertex (official `assignmentinv`).
    pub assignmentinv: Vec<u32>,
    /// `(m)` argmax_i Π_inv_ji: Y-sub vertex → X-sub vertex.
    pub y_to_x_pi_inv: Vec<u32>,
}

impl PairPrediction {
    /// The Y → X sub-mesh assignment of the chosen kind.
    pub fn y_to_x(&self, kind: Assignment) -> &[u32] {
        match kind {
            Assignment::Official => &self.assignmentinv,
            Assignment::PiInv => &self.y_to_x_pi_inv,
        }
    }
}

/// Runs Φ on both sub-meshes and the matcher (no rotation: deterministic, spec §9.8).
pub fn predict(model: &NeuroMorph, x: &PreparedShape, y: &PreparedShape, device: &Device) -> Result<PairPrediction> {
    let xi = x.input(device)?;
    let yi = y.input(device)?;
    let fx = model.features(&xi)?.detach();
    let fy = model.features(&yi)?.detach();
    let (pi, pi_inv) = matcher::soft_correspondence(&fx, &fy, model.config.sigma)?;
    let pi_y = pi.matmul(&yi.vert)?.detach();
    let argmax = |t: &Tensor| -> Result<Vec<u32>> { Ok(t.argmax(D::Minus1)?.to_vec1::<u32>()?) };
    let x_to_y = argmax(&pi)?;
    let assignmentinv = argmax(&pi.t()?.contiguous()?)?;
    let y_to_x_pi_inv = argmax(&pi_inv)?;
    if x_to_y.len() != x.sub.n_vertices() || assignmentinv.len() != y.sub.n_vertices() {
        return Err(InferError::Input("correspondence sizes do not match the sub-meshes".into()));
    }
    Ok(PairPrediction { x: xi, pi_y, x_to_y, assignmentinv, y_to_x_pi_inv })
}

/// Writes a point-to-point map: line i holds the 0-based target vertex of source vertex i.
pub fn write_point_map(path: &Path, map: &[u32]) -> Result<()> {
    crate::atomic::write_atomic_with(path, |w| {
        for v in map {
            writeln!(w, "{v}")?;
        }
        Ok(())
    })
    .map_err(|source| InferError::Io { path: path.to_path_buf(), source })
}
