//! The poses of one pair: the target on the source's sub-mesh (ΠY, from one of three
//! correspondence sources), the sub-mesh displacements at the requested times (Ψ, ARAP or
//! linear), and the metrics of a lifted pose against its source.

use candle_core::{DType, Tensor};
use serde::{Deserialize, Serialize};

use crate::eval::interpolation::{chamfer_one_sided, chamfer_symmetric, conformal_distortion, mips_energy};
use crate::geometry::arap::{arap_fit, ArapOptions};
use crate::geometry::measures::signed_volume;
use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::model::{ops::normalize_rows, ops::soft_map, NeuroMorph};

use super::error::{AugmentError, Result};
use super::shape::AugmentShape;

/// Where the target positions ΠY on the source's sub-mesh come from.
#[derive(Debug, Clone, Copy)]
pub enum Correspondence<'a> {
    /// The network's soft correspondence: ΠY = softmax_rows(σ F̂_S F̂_Tᵀ) Y (the paper).
    Model(&'a NeuroMorph),
    /// Source and target share one vertex order (SMPL/SURREAL, FAUST registrations): ΠY is the
    /// target's vertex at each sampled source vertex.
    SharedTopology,
    /// A dense full-resolution point map source → target (line i: target vertex of source vertex i).
    Map(&'a [u32]),
}

/// How the frames between the source and ΠY are made.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// X(t) = X + t·Ψ([X, ΠY − X, t]) (the paper).
    #[default]
    Model,
    /// X(t) = (1 − t)·X + t·ΠY: the baseline.
    Linear,
    /// No network in the frames: the source fitted as rigidly as possible to its targets (the
    /// full mesh to every vertex's target with a dense correspondence, else the sub-mesh to
    /// ΠY), and the frames between by interpolating each cell's rotation
    /// ([`crate::geometry::arap`]).
    Arap,
}

impl Interpolation {
    /// `model`, `linear` or `arap`.
    pub fn label(self) -> &'static str {
        match self {
            Self::Model => "model",
            Self::Linear => "linear",
            Self::Arap => "arap",
        }
    }
}

/// The target vertex of every full-resolution source vertex when the correspondence is dense
/// (a shared vertex order or a map), checked against both shapes; `None` for the network's soft
/// Π, which is defined on the sub-mesh only.
fn dense_map<'a>(
    c: Correspondence<'a>,
    s: &AugmentShape,
    t: &AugmentShape,
) -> Result<Option<std::borrow::Cow<'a, [u32]>>> {
    let (ns, nt) = (s.prepared.full.n_vertices(), t.prepared.full.n_vertices());
    let map = match c {
        Correspondence::Model(_) => return Ok(None),
        Correspondence::SharedTopology => {
            if ns != nt {
                return Err(AugmentError::Input(format!(
                    "shared_topology: {} has {ns} vertices, {} has {nt}",
                    s.name(),
                    t.name()
                )));
            }
            std::borrow::Cow::Owned((0..ns as u32).collect())
        }
        Correspondence::Map(map) => {
            if map.len() != ns {
                return Err(AugmentError::Input(format!("map has {} entries for {ns} source vertices", map.len())));
            }
            std::borrow::Cow::Borrowed(map)
        }
    };
    if let Some(&k) = map.iter().find(|&&k| k as usize >= nt) {
        return Err(AugmentError::Input(format!("target vertex {k} out of range (target has {nt})")));
    }
    Ok(Some(map))
}

/// ΠY [n_sub(S), 3] (f32, in the target's normalised coordinates, which the network pairs with
/// the source's: both are centred with area 0.44).
pub fn target_on_source(c: Correspondence<'_>, s: &AugmentShape, t: &AugmentShape) -> Result<Tensor> {
    let device = s.input.vert.device();
    match dense_map(c, s, t)? {
        None => {
            let Correspondence::Model(model) = c else { unreachable!("only the network's Π is not dense") };
            let (fs, ft) = match (&s.features, &t.features) {
                (Some(a), Some(b)) => (a, b),
                _ => return Err(AugmentError::Input("model correspondences need Φ of both shapes".into())),
            };
            // Only Π is needed (not Π_inv): one [n, m] softmax per pair instead of two.
            let pi = soft_map(&normalize_rows(fs)?, &normalize_rows(ft)?, model.config.sigma)?;
            Ok(pi.matmul(&t.input.vert)?.detach())
        }
        Some(map) => {
            let tv = t.prepared.full.vertices();
            let samples = &s.prepared.samples;
            let out: Vec<f32> = samples
                .iter()
                .flat_map(|&k| {
                    let v = tv[map[k as usize] as usize];
                    [v.x as f32, v.y as f32, v.z as f32]
                })
                .collect();
            Ok(Tensor::from_vec(out, (samples.len(), 3), device)?)
        }
    }
}

/// With a dense correspondence, the target of every full-resolution source vertex (the
/// target's normalised coordinates, f64); `None` for the network's Π.
pub fn full_targets(c: Correspondence<'_>, s: &AugmentShape, t: &AugmentShape) -> Result<Option<Vec<Vec3>>> {
    let tv = t.prepared.full.vertices();
    Ok(dense_map(c, s, t)?.map(|map| map.iter().map(|&k| tv[k as usize]).collect()))
}

/// A pose of a pair: the full-resolution mesh (original coordinates, on the source's faces and
/// vertex order) and the sub-mesh displacement it carries (normalised coordinates), which the
/// sub-mesh metric reads.
#[derive(Debug, Clone)]
pub struct Pose {
    /// The pose.
    pub mesh: Mesh,
    /// X(t) − X on the sub-mesh.
    pub sub_displacement: Vec<Vec3>,
}

/// The poses of a pair at `times`. Ψ and linear move the sub-mesh, and the full mesh follows
/// through the binding ([`AugmentShape::lift`]). ARAP fits the full mesh itself when `full`
/// (the dense targets of [`full_targets`]) is given: no lifting, whose creases would add to the
/// distortion; with the network's Π it fits the sub-mesh to ΠY and lifts like the others.
pub fn poses(
    how: Interpolation,
    model: Option<&NeuroMorph>,
    arap: &ArapOptions,
    s: &AugmentShape,
    pi_y: &Tensor,
    full: Option<&[Vec3]>,
    times: &[f64],
) -> Result<Vec<Pose>> {
    match (how, full) {
        (Interpolation::Arap, Some(targets)) => {
            let x = &s.prepared.full;
            let fit =
                arap_fit(x, targets, arap).map_err(|e| AugmentError::Input(format!("{}: ARAP fit: {e}", s.name())))?;
            tracing::debug!(
                shape = s.name(),
                iterations = fit.stats.iterations,
                converged = fit.stats.converged,
                "ARAP fit"
            );
            let sub = s.prepared.sub.vertices();
            times
                .iter()
                .map(|&t| {
                    let frame = fit.frame(t);
                    let sub_displacement =
                        s.prepared.samples.iter().zip(sub).map(|(&k, x)| frame[k as usize] - x).collect();
                    Ok(Pose { mesh: s.denormalize(&frame)?, sub_displacement })
                })
                .collect()
        }
        _ => sub_displacements(how, model, arap, s, pi_y, times)?
            .into_iter()
            .map(|d| Ok(Pose { mesh: s.lift(&d)?, sub_displacement: d }))
            .collect(),
    }
}

/// Sub-mesh displacements X(t) − X in normalised coordinates, one `(n_sub)` vector per time.
/// The model's are its f32 frames minus X (an exact 0 at t = 0); linear's are t·(ΠY − X);
/// ARAP's (with `arap`) the rotation-interpolated frames of the sub-mesh fitted to ΠY, minus X.
pub fn sub_displacements(
    how: Interpolation,
    model: Option<&NeuroMorph>,
    arap: &ArapOptions,
    s: &AugmentShape,
    pi_y: &Tensor,
    times: &[f64],
) -> Result<Vec<Vec<Vec3>>> {
    let n = s.prepared.sub.n_vertices();
    let rows = |t: &Tensor| -> Result<Vec<f64>> { Ok(t.to_dtype(DType::F64)?.flatten_all()?.to_vec1::<f64>()?) };
    let to_vecs = |d: &[f64]| d.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect::<Vec<_>>();
    match how {
        Interpolation::Linear => {
            let d = rows(&(pi_y - &s.input.vert)?)?;
            Ok(times.iter().map(|&t| to_vecs(&d).into_iter().map(|v| v * t).collect()).collect())
        }
        Interpolation::Arap => {
            let sub = &s.prepared.sub;
            let targets = to_vecs(&rows(pi_y)?);
            let fit = arap_fit(sub, &targets, arap)
                .map_err(|e| AugmentError::Input(format!("{}: ARAP fit of the sub-mesh: {e}", s.name())))?;
            let x = sub.vertices();
            Ok(times.iter().map(|&t| fit.frame(t).iter().zip(x).map(|(v, x)| v - x).collect()).collect())
        }
        Interpolation::Model => {
            let model = model.ok_or_else(|| AugmentError::Input("model interpolation needs a checkpoint".into()))?;
            let fr = model.interpolate(&s.input, pi_y, times)?.detach();
            let d = rows(&fr.broadcast_sub(&s.input.vert.unsqueeze(0)?)?)?;
            Ok((0..times.len()).map(|k| to_vecs(&d[k * n * 3..(k + 1) * n * 3])).collect())
        }
    }
}

/// Metrics of one pose against its source, in normalised coordinates (area 0.44, as the
/// official evaluation): NaN where a metric is undefined (e.g. the volume of an open mesh).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMetrics {
    /// Official conformal distortion (mean over all triangles; 0 for an isometry) of the
    /// full-resolution pose.
    pub conformal_distortion: f64,
    /// The same metric on the sub-mesh frame the network (or the linear baseline) produced,
    /// against the undeformed sub-mesh: where the official evaluation measures it (the network's
    /// own frames, before any lifting to the full mesh). For ARAP frames of the full mesh, those
    /// frames read at the sub-mesh's vertices. `None` in ledgers written before it existed.
    #[serde(default)]
    pub conformal_distortion_sub: Option<f64>,
    /// Mean MIPS energy σ₁/σ₂ + σ₂/σ₁ (2 for a conformal map).
    pub mips: f64,
    /// Enclosed volume of the pose over the source's.
    pub volume_ratio: f64,
    /// Symmetric vertex Chamfer distance to the target, at t = 1 only.
    pub chamfer_to_target: Option<f64>,
    /// The official Chamfer of spec §7.3: one-sided, unsquared, the mean over the pose's vertices
    /// of the distance to the nearest target vertex (X(1) → Y), at t = 1 only. A pose that stays
    /// put scores low distortion and high here, so the two are read together. `None` in ledgers
    /// written before it existed.
    #[serde(default)]
    pub chamfer_x1_to_y: Option<f64>,
}

/// Metrics of `pose` (original coordinates, on the source's faces) of pair (s, t) at `time`;
/// `sub_displacement` is the sub-mesh displacement (normalised coordinates) it was lifted from.
pub fn pose_metrics(
    s: &AugmentShape,
    t: &AugmentShape,
    pose: &Mesh,
    sub_displacement: &[Vec3],
    time: f64,
) -> PoseMetrics {
    let v = s.normalize(pose.vertices());
    let reference = &s.prepared.full;
    let sub = &s.prepared.sub;
    let sub_frame: Vec<Vec3> = sub.vertices().iter().zip(sub_displacement).map(|(x, d)| x + d).collect();
    let conformal_distortion_sub = conformal_distortion(sub, &sub_frame).ok().filter(|d| !d.is_nan());
    let conformal_distortion = conformal_distortion(reference, &v).unwrap_or(f64::NAN);
    let mips = mips_energy(reference, &v).unwrap_or(f64::NAN);
    let volume_ratio = if s.volume != 0.0 { signed_volume(&v, reference.faces()) / s.volume } else { f64::NAN };
    let chamfer_to_target =
        (time == 1.0).then(|| chamfer_symmetric(&v, t.prepared.full.vertices()).unwrap_or(f64::NAN));
    let chamfer_x1_to_y = (time == 1.0).then(|| chamfer_one_sided(&v, t.prepared.full.vertices()).unwrap_or(f64::NAN));
    PoseMetrics {
        conformal_distortion,
        conformal_distortion_sub,
        mips,
        volume_ratio,
        chamfer_to_target,
        chamfer_x1_to_y,
    }
}
