//! Interpolation sequences: per-frame conformal distortion (official formula, exact mean over all
//! triangles), MIPS energy, volume change and one-sided Chamfer distance to the target.

use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::mesh::io::read_mesh;
use crate::mesh::Mesh;

use super::config::SequenceConfig;
use super::error::EvalError;
use super::interpolation::{chamfer_one_sided, conformal_distortion, mips_energy, volume_change};

/// A sequence held in memory: the reference X and frames X(t) on X's triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct InterpolationSequence {
    /// Label.
    pub name: String,
    /// Reference (rest positions, triangles).
    pub reference: Mesh,
    /// Frames, each `(n_vertices)` positions.
    pub frames: Vec<Vec<Vec3>>,
    /// Target Y for the Chamfer distance.
    pub target: Option<Mesh>,
}

impl InterpolationSequence {
    /// Reads the meshes of a [`SequenceConfig`]; every frame must have the reference's vertex count.
    pub fn read(c: &SequenceConfig) -> Result<Self, EvalError> {
        let rd = |p: &std::path::Path| read_mesh(p).map_err(|e| EvalError::io(p, e.kind));
        let reference = rd(&c.reference)?;
        let frames = c
            .frames
            .iter()
            .map(|p| {
                let m = rd(p)?;
                if m.n_vertices() != reference.n_vertices() {
                    return Err(EvalError::io(
                        p,
                        format!("frame has {} vertices, the reference {}", m.n_vertices(), reference.n_vertices()),
                    ));
                }
                Ok(m.into_parts().0)
            })
            .collect::<Result<_, _>>()?;
        let target = c.target.as_deref().map(rd).transpose()?;
        Ok(Self { name: c.name.clone(), reference, frames, target })
    }
}

/// Triangle soup for drawing: positions and faces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshData {
    /// Positions, `(n_vertices, 3)`.
    pub vertices: Vec<[f64; 3]>,
    /// Faces, `(n_faces, 3)`.
    pub faces: Vec<[u32; 3]>,
}

impl MeshData {
    /// Copy of a mesh.
    pub fn of(mesh: &Mesh) -> Self {
        Self::with_positions(mesh, mesh.vertices())
    }
    /// A mesh's faces on other positions (same vertex count).
    pub fn with_positions(mesh: &Mesh, positions: &[Vec3]) -> Self {
        Self { vertices: positions.iter().map(|v| [v.x, v.y, v.z]).collect(), faces: mesh.faces().to_vec() }
    }
}

/// Metrics of one sequence, one value per frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SequenceResult {
    /// Label.
    pub name: String,
    /// Official conformal distortion, exact mean over triangles, `(n_frames)`.
    #[serde(deserialize_with = "super::summary::nan_as_null::vec")]
    pub conformal_distortion: Vec<f64>,
    /// Mean MIPS energy σ₁/σ₂ + σ₂/σ₁ (2 for a conformal frame), `(n_frames)`.
    #[serde(deserialize_with = "super::summary::nan_as_null::vec")]
    pub mips: Vec<f64>,
    /// Volume change V/V₀ + V₀/V − 2, `(n_frames)` (`None` where a volume is zero).
    pub volume_change: Vec<Option<f64>>,
    /// One-sided Chamfer distance frame → target (unsquared, mean over frame vertices), `(n_frames)`;
    /// empty without a target.
    #[serde(deserialize_with = "super::summary::nan_as_null::vec")]
    pub chamfer_to_target: Vec<f64>,
    /// Mean conformal distortion over frames.
    #[serde(deserialize_with = "super::summary::nan_as_null::f64")]
    pub mean_conformal_distortion: f64,
    /// Up to [`STRIP_FRAMES`] frames (evenly chosen, last included) for drawing, with their indices.
    pub strip: Vec<(usize, MeshData)>,
    /// The target, for drawing at the end of the strip.
    pub target: Option<MeshData>,
}

/// Frames kept for the report's strip.
pub const STRIP_FRAMES: usize = 6;

/// Measures a sequence.
pub fn evaluate_sequence(s: &InterpolationSequence) -> Result<SequenceResult, EvalError> {
    if s.frames.is_empty() {
        return Err(EvalError::NoFrames);
    }
    let mut cd = Vec::new();
    let mut mips = Vec::new();
    let mut vol = Vec::new();
    let mut ch = Vec::new();
    for (k, f) in s.frames.iter().enumerate() {
        let tag = |e: EvalError| match e {
            EvalError::VertexCountMismatch { expected, got, .. } => {
                EvalError::VertexCountMismatch { frame: k, expected, got }
            }
            other => other,
        };
        cd.push(conformal_distortion(&s.reference, f).map_err(tag)?);
        mips.push(mips_energy(&s.reference, f).map_err(tag)?);
        vol.push(volume_change(&s.reference, f).ok());
        if let Some(t) = &s.target {
            ch.push(chamfer_one_sided(f, t.vertices())?);
        }
    }
    let n = s.frames.len();
    let mut picks: Vec<usize> = (0..STRIP_FRAMES.min(n))
        .map(|i| if STRIP_FRAMES.min(n) == 1 { n - 1 } else { i * (n - 1) / (STRIP_FRAMES.min(n) - 1) })
        .collect();
    picks.dedup();
    Ok(SequenceResult {
        name: s.name.clone(),
        mean_conformal_distortion: super::summary::mean(&cd),
        conformal_distortion: cd,
        mips,
        volume_change: vol,
        chamfer_to_target: ch,
        strip: picks.into_iter().map(|i| (i, MeshData::with_positions(&s.reference, &s.frames[i]))).collect(),
        target: s.target.as_ref().map(MeshData::of),
    })
}
