//! Test-time adaptation: a few Adam steps of the unsupervised loss (spec §4, with the geodesic
//! term) on the very pair to be matched, starting from the trained weights, before matching.
//! The loss needs no labels, so a pair can pull the network towards its own shapes; the price is
//! K forward and backward passes (plus the two sub-mesh geodesic matrices) per pair.
//!
//! Deterministic: the pair is used as given (no remeshing, no rotation), one pair per step.

use candle_core::{DType, Device};
use serde::{Deserialize, Serialize};

use crate::geometry::geodesic::{distance_matrix, GeodesicMethod};
use crate::geometry::vertex_normals_neuromorph;
use crate::infer::PreparedShape;
use crate::model::loss::N_NORMALIZE;
use crate::model::optim::{Adam, ParamsAdam};
use crate::model::NeuroMorph;

use super::checkpoint::{set_vars, sorted_vars, LoadedModel};
use super::dataset::{PairSample, ShapeSample};
use super::error::{Result, TrainError};
use super::schedule::{is_one, one, Phase};
use super::trainer::{pair_loss, Trainable};

fn default_lr() -> f64 {
    1e-4
}
fn default_lambda_geo() -> f64 {
    50.0
}
fn is_zero(v: &usize) -> bool {
    *v == 0
}
fn is_all(v: &Trainable) -> bool {
    *v == Trainable::All
}

/// How a model adapts to a pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptConfig {
    /// Adam steps (0: no adaptation).
    pub steps: usize,
    /// Learning rate (default 1e-4, the official training rate).
    #[serde(default = "default_lr")]
    pub lr: f64,
    /// Weight of the geodesic term (default 50, the official).
    #[serde(default = "default_lambda_geo")]
    pub lambda_geo: f64,
    /// What adapts (default `all`, what `match` uses to improve the correspondence);
    /// `interpolator` tunes Ψ alone on the network's own Π, for better frames of the pair
    /// (`augment`). The fields below keep their defaults out of files and cache keys.
    #[serde(default, skip_serializing_if = "is_all")]
    pub trainable: Trainable,
    /// Intermediate time steps of the adaptation loss (default 0: the frame t = 1 only).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub num_timesteps: usize,
    /// λ_arap of the adaptation loss (default 1, the official weight).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub lambda_arap: f64,
}

impl AdaptConfig {
    /// `steps` Adam steps at `lr` of the official loss (T0, λ_geo 50) on the whole network.
    pub fn new(steps: usize, lr: f64) -> Self {
        AdaptConfig {
            steps,
            lr,
            lambda_geo: default_lambda_geo(),
            trainable: Trainable::All,
            num_timesteps: 0,
            lambda_arap: 1.0,
        }
    }
}

impl AdaptConfig {
    /// Checks the settings.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let lr_ok = self.lr.is_finite() && self.lr > 0.0;
        let lambda_ok = self.lambda_geo.is_finite() && self.lambda_geo >= 0.0;
        if !(lr_ok && lambda_ok) {
            return Err(format!("adapt: lr = {}, lambda_geo = {} (need lr > 0, λ ≥ 0)", self.lr, self.lambda_geo));
        }
        if !(self.lambda_arap.is_finite() && self.lambda_arap > 0.0) || self.num_timesteps > 63 {
            return Err(format!(
                "adapt: lambda_arap = {}, num_timesteps = {} (need λ_arap > 0, at most 63 steps)",
                self.lambda_arap, self.num_timesteps
            ));
        }
        Ok(())
    }
}

/// A prepared shape as a training sample: its sub-mesh, official normals, and clamped sub-mesh
/// geodesics (fast marching, as preprocessing computes them).
pub fn adapt_sample(s: &PreparedShape) -> Result<ShapeSample> {
    let mut sample = adapt_sample_without_distances(s);
    let d = distance_matrix(&s.sub, GeodesicMethod::FastMarching)
        .map_err(|e| TrainError::dataset(format!("{}: sub-mesh geodesics", s.name), e))?;
    sample.dist = Some(d.clamped().data);
    Ok(sample)
}

/// As [`adapt_sample`] without the geodesics: enough for an adaptation without the geodesic
/// term (`trainable = interpolator`, or λ_geo = 0).
pub fn adapt_sample_without_distances(s: &PreparedShape) -> ShapeSample {
    let vert: Vec<[f32; 3]> = s.sub.vertices().iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
    let faces = s.sub.faces().to_vec();
    let normal = vertex_normals_neuromorph(&vert, &faces);
    ShapeSample {
        name: s.name.clone(),
        idx: (0..vert.len() as u32).collect(),
        vert,
        normal,
        faces,
        remeshing: None,
        dist: None,
    }
}

/// A copy of `loaded`'s network after `cfg.steps` Adam steps on the pair (X, Y), given as
/// samples ([`adapt_sample`]); `loaded` itself is left unchanged.
pub fn adapt_to_pair(
    loaded: &LoadedModel,
    x: &ShapeSample,
    y: &ShapeSample,
    cfg: &AdaptConfig,
    device: &Device,
) -> Result<NeuroMorph> {
    cfg.validate().map_err(TrainError::Config)?;
    let (varmap, model) = NeuroMorph::init(loaded.meta.model.clone(), 0, DType::F32, device)?;
    let (names, values): (Vec<String>, Vec<candle_core::Tensor>) = sorted_vars(&loaded.varmap)?
        .into_iter()
        .map(|(n, v)| Ok((n, v.as_tensor().copy()?)))
        .collect::<Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    set_vars(&varmap, &names, &values, std::path::Path::new("<trained weights>"))?;
    if cfg.steps == 0 {
        return Ok(model);
    }
    let vars: Vec<_> = sorted_vars(&varmap)?.into_iter().map(|(_, v)| v).collect();
    let mut adam = Adam::new(vars, ParamsAdam { lr: cfg.lr, ..ParamsAdam::default() })?;
    let sample = PairSample { pair: 0, x: x.clone(), y: y.clone(), angle: 0.0 };
    let phase = Phase { lambda_arap: cfg.lambda_arap, ..Phase::new(0, cfg.num_timesteps, cfg.lambda_geo) };
    for step in 0..cfg.steps {
        let (loss, terms) = pair_loss(&model, &sample, phase, N_NORMALIZE, cfg.trainable, device)?;
        if !terms.total.is_finite() {
            return Err(TrainError::NonFinite {
                value: terms.total,
                epoch: step as u64,
                pair: 0,
                x: x.name.clone(),
                y: y.name.clone(),
            });
        }
        let grads = loss.backward()?;
        adam.step(&grads)?;
    }
    Ok(model)
}
