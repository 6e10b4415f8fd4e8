//! Named training presets: the paper's settings, a CPU preset that learns useful
//! correspondences on a 2-core machine within about an hour, and a demo preset for a
//! minute-long smoke run. `docs/train.md` lists what each changes relative to the paper.

use serde::{Deserialize, Serialize};

use crate::model::NeuroMorphConfig;

use super::schedule::{LrSchedule, Phase, Schedule};
use super::trainer::TrainConfig;

/// A named set of preprocessing and training settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Spec §5: 2000-vertex sub-meshes, remeshings 200–2000, H = 128, 600 epochs of all pairs,
    /// the official schedule, validation and checkpoints every 10 epochs.
    Paper,
    /// 2-core CPU, under 45 minutes: 600-vertex sub-meshes, remeshings 300–600, H = 128, 160
    /// random pairs per epoch, 112 epochs; Adam at lr 1e-3 (20 warm-up steps, cosine decay to
    /// 5 %) with 4 pairs per step, so 4480 steps instead of the first preset's 500 at 1e-4; T0
    /// for 96 epochs, then T1 for 16, the geodesic term on throughout (docs/accuracy.md).
    Cpu,
    /// Smoke run on generated shapes: 300-vertex sub-meshes, H = 32, 32 pairs per epoch, 6 epochs.
    Demo,
}

/// The settings of a preset.
#[derive(Debug, Clone, PartialEq)]
pub struct PresetValues {
    /// Sub-mesh resolution (vertices) of preprocessing and inference.
    pub resolution: usize,
    /// Number of random remeshings per shape.
    pub remesh_count: usize,
    /// Smallest remeshing resolution.
    pub remesh_min: usize,
    /// Largest remeshing resolution (`None`: the sub-mesh).
    pub remesh_max: Option<usize>,
    /// Training settings (seed 0: the caller sets the run seed).
    pub train: TrainConfig,
}

impl Preset {
    /// The preset's settings.
    pub fn values(self) -> PresetValues {
        match self {
            Preset::Paper => PresetValues {
                resolution: 2000,
                remesh_count: 200,
                remesh_min: 200,
                remesh_max: None,
                train: TrainConfig::default(),
            },
            Preset::Cpu => PresetValues {
                resolution: 600,
                remesh_count: 32,
                remesh_min: 300,
                remesh_max: None,
                train: TrainConfig {
                    epochs: 112,
                    pairs_per_step: 4,
                    pairs_per_epoch: Some(160),
                    lr: 1e-3,
                    lr_schedule: LrSchedule { warmup_steps: 20, final_fraction: Some(0.05) },
                    schedule: phases(&[(0, 0, 50.0), (96, 1, 50.0)]),
                    validate_every: 4,
                    val_pairs: Some(10),
                    checkpoint_every: 1,
                    checkpoint_every_steps: 25,
                    ..TrainConfig::default()
                },
            },
            Preset::Demo => PresetValues {
                resolution: 300,
                remesh_count: 8,
                remesh_min: 200,
                remesh_max: None,
                train: TrainConfig {
                    model: NeuroMorphConfig { hidden: 32, ..NeuroMorphConfig::default() },
                    epochs: 6,
                    pairs_per_epoch: Some(32),
                    lr: 1e-3,
                    schedule: phases(&[(0, 0, 50.0), (4, 1, 0.0)]),
                    validate_every: 2,
                    val_pairs: Some(8),
                    checkpoint_every: 1,
                    ..TrainConfig::default()
                },
            },
        }
    }
}

fn phases(p: &[(u64, usize, f64)]) -> Schedule {
    let v = p
        .iter()
        .map(|&(from_epoch, num_timesteps, lambda_geo)| Phase::new(from_epoch, num_timesteps, lambda_geo))
        .collect();
    // The tables above are valid by construction; fall back to the official schedule otherwise.
    Schedule::new(v).unwrap_or_default()
}
