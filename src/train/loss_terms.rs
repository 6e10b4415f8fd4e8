//! The loss terms training logs and sums: the official "arap" (ℓ − ℓ_align − ℓ_geo), "reg"
//! (ℓ_align), ℓ_geo and the total ℓ. Checkpoints store them as the array `[arap, reg, geo, total]`.

use serde::{Deserialize, Serialize};

/// The logged loss terms of one pair, or their sum or mean over several.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 4]", into = "[f64; 4]")]
pub struct LossTerms {
    /// ℓ − ℓ_align − ℓ_geo (the official "arap" column).
    pub arap: f64,
    /// ℓ_align (the official "reg" column).
    pub reg: f64,
    /// ℓ_geo.
    pub geo: f64,
    /// The total loss ℓ.
    pub total: f64,
}

impl LossTerms {
    /// Adds `other` term by term.
    pub fn add(&mut self, other: &Self) {
        self.arap += other.arap;
        self.reg += other.reg;
        self.geo += other.geo;
        self.total += other.total;
    }

    /// Every term divided by `count` (the mean of a sum over `count` pairs).
    pub fn mean_over(&self, count: f64) -> Self {
        Self { arap: self.arap / count, reg: self.reg / count, geo: self.geo / count, total: self.total / count }
    }
}

impl From<[f64; 4]> for LossTerms {
    fn from([arap, reg, geo, total]: [f64; 4]) -> Self {
        Self { arap, reg, geo, total }
    }
}

impl From<LossTerms> for [f64; 4] {
    fn from(t: LossTerms) -> Self {
        [t.arap, t.reg, t.geo, t.total]
    }
}
