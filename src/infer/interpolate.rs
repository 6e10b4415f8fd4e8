//! Interpolation frames X(t) = X + t·Ψ([X, ΠY − X, t]) at any times (spec §3), returned as meshes
//! on X's sub-mesh triangulation.

use candle_core::DType;
use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::model::NeuroMorph;

use super::error::{InferError, Result};
use super::matching::PairPrediction;
use super::prepare::PreparedShape;

/// Coordinates of the written frames.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum FrameSpace {
    /// X's own coordinates (the normalisation undone): frame 0 is X's sub-mesh exactly.
    #[default]
    Original,
    /// The normalised coordinates the network works in (centred, area 0.44).
    Normalized,
}

/// One mesh per time in `times`. The displacement of each frame, (X(t) − X) in the network's f32,
/// is added to X's f64 coordinates, so t = 0 reproduces X bit for bit (its displacement is an exact 0).
pub fn frames(
    model: &NeuroMorph,
    x: &PreparedShape,
    pred: &PairPrediction,
    times: &[f64],
    space: FrameSpace,
) -> Result<Vec<Mesh>> {
    if times.is_empty() {
        return Ok(Vec::new());
    }
    if let Some(t) = times.iter().find(|t| !t.is_finite()) {
        return Err(InferError::Input(format!("time {t} is not finite")));
    }
    let n = x.sub.n_vertices();
    let fr = model.interpolate(&pred.x, &pred.pi_y, times)?.detach();
    let disp = fr.broadcast_sub(&pred.x.vert.unsqueeze(0)?)?.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?;
    let (base, scale): (Vec<Vec3>, f64) = match space {
        FrameSpace::Normalized => (x.sub.vertices().to_vec(), 1.0),
        FrameSpace::Original => (x.sub_original_vertices(), x.norm.scale),
    };
    (0..times.len())
        .map(|k| {
            let d = &disp[k * n * 3..(k + 1) * n * 3];
            let v = base
                .iter()
                .enumerate()
                .map(|(i, b)| b + Vec3::new(d[3 * i], d[3 * i + 1], d[3 * i + 2]) / scale)
                .collect();
            Mesh::new(v, x.sub.faces().to_vec()).map_err(|source| InferError::Mesh { name: x.name.clone(), source })
        })
        .collect()
}
