//! The epoch schedule of the number of intermediate time steps and λ_geo (spec §5).

use serde::{Deserialize, Serialize};

/// From epoch `from_epoch` on (until the next phase): `num_timesteps` intermediate steps
/// (T = num_timesteps + 1 frames), the geodesic-loss weight `lambda_geo` (0 = off) and the
/// ARAP weight `lambda_arap` (official 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    /// First epoch (0-based) of this phase.
    pub from_epoch: u64,
    /// Intermediate time steps (0 → one frame t = 1).
    pub num_timesteps: usize,
    /// Weight of the geodesic loss.
    pub lambda_geo: f64,
    /// Weight of the ARAP path loss (official 1). ARAP is a sum over edges (∝ n) while the
    /// alignment and geodesic terms are means, so at n vertices the official balance of its
    /// 2000-vertex training is λ_arap ≈ 2000/n. Left out of files and hashes when 1, so
    /// schedules written before the field existed keep their trajectory hash.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub lambda_arap: f64,
}

/// Serde default of a weight that is 1 unless given (also `AdaptConfig::lambda_arap`).
pub(crate) fn one() -> f64 {
    1.0
}

/// Leaves a weight of 1 out of files and hashes.
pub(crate) fn is_one(v: &f64) -> bool {
    *v == 1.0
}

impl Phase {
    /// A phase with the official ARAP weight.
    pub fn new(from_epoch: u64, num_timesteps: usize, lambda_geo: f64) -> Self {
        Phase { from_epoch, num_timesteps, lambda_geo, lambda_arap: 1.0 }
    }
}

/// Phases sorted by `from_epoch`, the first starting at epoch 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Phase>", into = "Vec<Phase>")]
pub struct Schedule {
    phases: Vec<Phase>,
}

impl Schedule {
    /// Validates: at least one phase, the first at epoch 0, strictly increasing epochs,
    /// finite non-negative λ_geo, at most 63 time steps.
    pub fn new(phases: Vec<Phase>) -> Result<Self, String> {
        let first = phases.first().ok_or("the schedule needs at least one phase")?;
        if first.from_epoch != 0 {
            return Err(format!("the first phase starts at epoch {}, not 0", first.from_epoch));
        }
        for w in phases.windows(2) {
            if w[1].from_epoch <= w[0].from_epoch {
                return Err(format!("phase epochs must increase: {} then {}", w[0].from_epoch, w[1].from_epoch));
            }
        }
        for p in &phases {
            if !(p.lambda_geo.is_finite() && p.lambda_geo >= 0.0) {
                return Err(format!("lambda_geo = {} at epoch {} (need finite ≥ 0)", p.lambda_geo, p.from_epoch));
            }
            if !(p.lambda_arap.is_finite() && p.lambda_arap > 0.0) {
                return Err(format!("lambda_arap = {} at epoch {} (need finite > 0)", p.lambda_arap, p.from_epoch));
            }
            if p.num_timesteps > 63 {
                return Err(format!("num_timesteps = {} at epoch {} (at most 63)", p.num_timesteps, p.from_epoch));
            }
        }
        Ok(Self { phases })
    }

    /// The official FAUST schedule (`SettingsFaust(increase_thresh = 300)`): epochs 0–299 T0 with
    /// λ_geo = 50, 300–449 T1, 450–524 T3, 525–… T7, geodesic loss off after epoch 299.
    pub fn official_faust() -> Self {
        Self::scaled_official(600)
    }

    /// The official schedule compressed to `epochs` epochs with the same proportions
    /// (½, ¾, ⅞ of the run); `scaled_official(600)` is the official one.
    pub fn scaled_official(epochs: u64) -> Self {
        let at = |num: u64| (epochs * num) / 8;
        let mut phases = vec![Phase::new(0, 0, 50.0)];
        for (num, t) in [(4, 1), (6, 3), (7, 7)] {
            let e = at(num);
            if e > phases.last().map_or(0, |p| p.from_epoch) {
                phases.push(Phase::new(e, t, 0.0));
            }
        }
        Self { phases }
    }

    /// The phase in force at `epoch`.
    pub fn at(&self, epoch: u64) -> Phase {
        *self.phases.iter().rev().find(|p| p.from_epoch <= epoch).unwrap_or(&self.phases[0])
    }

    /// The phases.
    pub fn phases(&self) -> &[Phase] {
        &self.phases
    }
}

impl Default for Schedule {
    fn default() -> Self {
        Self::official_faust()
    }
}

impl TryFrom<Vec<Phase>> for Schedule {
    type Error = String;
    fn try_from(v: Vec<Phase>) -> Result<Self, String> {
        Self::new(v)
    }
}

impl From<Schedule> for Vec<Phase> {
    fn from(s: Schedule) -> Self {
        s.phases
    }
}

/// The learning rate over a run, as a factor of the configured (peak) rate: an optional linear
/// warm-up, then an optional cosine decay to `final_fraction` at the last step. The default is
/// constant (the official). The decay spans the configured epochs, so extending a finished run
/// with more epochs changes the rate of the later steps.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LrSchedule {
    /// Steps of linear warm-up: step s < warmup_steps uses (s + 1)/warmup_steps of the rate.
    pub warmup_steps: u64,
    /// Cosine decay to this fraction of the rate at the last step (`None`: no decay).
    pub final_fraction: Option<f64>,
}

impl LrSchedule {
    /// True for the constant rate.
    pub fn is_constant(&self) -> bool {
        self.warmup_steps == 0 && self.final_fraction.is_none()
    }

    /// Checks the decay fraction.
    pub fn validate(&self) -> Result<(), String> {
        match self.final_fraction {
            Some(f) if !(f.is_finite() && (0.0..=1.0).contains(&f)) => {
                Err(format!("lr_schedule.final_fraction = {f} (need 0 ≤ f ≤ 1)"))
            }
            _ => Ok(()),
        }
    }

    /// Factor of step `step` (0-based) of a run of `total` steps; exactly 1 when constant.
    pub fn factor(&self, step: u64, total: u64) -> f64 {
        let warm = if step < self.warmup_steps { (step + 1) as f64 / self.warmup_steps as f64 } else { 1.0 };
        let decay = match self.final_fraction {
            Some(f) => {
                let p = (step as f64 / total.max(1) as f64).min(1.0);
                f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * p).cos())
            }
            None => 1.0,
        };
        warm * decay
    }
}
