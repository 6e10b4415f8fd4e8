//! Statistics of errors: per-pair statistics and per-method summaries (means, medians,
//! quantiles, counts, mean curves).

use serde::{Deserialize, Serialize};

use super::geodesic_error::cumulative_curve;

/// Deserialisers that read JSON `null` as NaN: serde_json writes non-finite floats as `null`
/// (e.g. the mean of a method whose every pair failed, an infinite MIPS energy), and a result
/// must load back. An infinity therefore loads as NaN.
pub mod nan_as_null {
    use serde::{Deserialize, Deserializer};

    /// One float.
    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
    /// A list of floats.
    pub fn vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
    }
    /// A list of (q, value) pairs.
    pub fn pairs<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(f64, f64)>, D::Error> {
        Ok(Vec::<(Option<f64>, Option<f64>)>::deserialize(d)?
            .into_iter()
            .map(|(a, b)| (a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)))
            .collect())
    }
}

/// Quantiles reported in summaries.
pub const SUMMARY_QUANTILES: [f64; 7] = [0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95];

/// Quantile `q` ∈ [0, 1] of ascending `sorted` values, linear interpolation between order
/// statistics (numpy's default); NaN for an empty slice.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Mean (NaN for an empty slice).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// A value with its threshold, e.g. the fraction of points with error ≤ threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AtThreshold {
    /// Threshold (√area units).
    pub threshold: f64,
    /// Fraction in [0, 1].
    pub fraction: f64,
}

/// Statistics of one pair's point errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairStats {
    /// Points evaluated.
    pub n_points: usize,
    /// Points predicted into another connected component (see `PointErrors`).
    pub n_unreachable: usize,
    /// Mean error (the protocol's per-pair number).
    pub mean: f64,
    /// Median error.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
    /// Largest error.
    pub max: f64,
    /// Fraction at or below each reported threshold.
    pub under: Vec<AtThreshold>,
    /// Fraction at or below each curve threshold, `(n_thresholds)`.
    pub curve: Vec<f64>,
    /// Area under the curve divided by the threshold range (1 = every point exact).
    pub auc: f64,
}

impl PairStats {
    /// Statistics of `errors` for the curve `thresholds` and the `reported` thresholds.
    pub fn of(errors: &[f64], n_unreachable: usize, thresholds: &[f64], reported: &[f64]) -> Self {
        let mut sorted = errors.to_vec();
        sorted.sort_by(f64::total_cmp);
        let curve = cumulative_curve(&sorted, thresholds);
        let under = cumulative_curve(&sorted, reported)
            .into_iter()
            .zip(reported)
            .map(|(fraction, &threshold)| AtThreshold { threshold, fraction })
            .collect();
        Self {
            n_points: errors.len(),
            n_unreachable,
            mean: mean(&sorted),
            median: quantile_sorted(&sorted, 0.5),
            p90: quantile_sorted(&sorted, 0.9),
            max: sorted.last().copied().unwrap_or(f64::NAN),
            under,
            auc: curve_auc(thresholds, &curve),
            curve,
        }
    }
}

/// Trapezoidal area under a curve over its threshold range, divided by the range.
pub fn curve_auc(thresholds: &[f64], curve: &[f64]) -> f64 {
    if thresholds.len() < 2 {
        return curve.first().copied().unwrap_or(f64::NAN);
    }
    let range = thresholds[thresholds.len() - 1] - thresholds[0];
    let area: f64 = thresholds.windows(2).zip(curve.windows(2)).map(|(t, c)| (t[1] - t[0]) * 0.5 * (c[0] + c[1])).sum();
    area / range
}

/// Summary of one method over all its evaluated pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodSummary {
    /// Pairs evaluated.
    pub n_pairs: usize,
    /// Pairs that failed (missing or malformed map...).
    pub n_failed: usize,
    /// Points over all pairs.
    pub n_points: usize,
    /// Unreachable predictions over all pairs.
    pub n_unreachable: usize,
    /// Mean over pairs of the per-pair mean error: the number papers report (×100 in tables).
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub mean_error: f64,
    /// Median over pairs of the per-pair mean error.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub median_pair_mean: f64,
    /// Quantiles of the per-pair mean errors, `SUMMARY_QUANTILES`.
    #[serde(deserialize_with = "nan_as_null::pairs")]
    pub pair_mean_quantiles: Vec<(f64, f64)>,
    /// Mean over all points pooled (weights pairs by their point counts).
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub pooled_mean: f64,
    /// Quantiles of all point errors pooled, `SUMMARY_QUANTILES` (median at 0.5).
    #[serde(deserialize_with = "nan_as_null::pairs")]
    pub pooled_quantiles: Vec<(f64, f64)>,
    /// Mean over pairs of the fraction at or below each reported threshold.
    pub under: Vec<AtThreshold>,
    /// Mean over pairs of the per-pair curves, `(n_thresholds)`.
    #[serde(deserialize_with = "nan_as_null::vec")]
    pub curve: Vec<f64>,
    /// Area under `curve` over the threshold range.
    #[serde(deserialize_with = "nan_as_null::f64")]
    pub auc: f64,
}

impl MethodSummary {
    /// Summary from the pairs' statistics and all their point errors pooled.
    pub fn of(pairs: &[&PairStats], pooled: &mut [f64], n_failed: usize, thresholds: &[f64], reported: &[f64]) -> Self {
        pooled.sort_by(f64::total_cmp);
        let mut means: Vec<f64> = pairs.iter().map(|p| p.mean).collect();
        means.sort_by(f64::total_cmp);
        let n = pairs.len().max(1) as f64;
        let curve: Vec<f64> =
            (0..thresholds.len()).map(|i| pairs.iter().map(|p| p.curve[i]).sum::<f64>() / n).collect();
        let under = reported
            .iter()
            .enumerate()
            .map(|(i, &threshold)| AtThreshold {
                threshold,
                fraction: pairs.iter().map(|p| p.under[i].fraction).sum::<f64>() / n,
            })
            .collect();
        Self {
            n_pairs: pairs.len(),
            n_failed,
            n_points: pooled.len(),
            n_unreachable: pairs.iter().map(|p| p.n_unreachable).sum(),
            mean_error: mean(&means),
            median_pair_mean: quantile_sorted(&means, 0.5),
            pair_mean_quantiles: SUMMARY_QUANTILES.iter().map(|&q| (q, quantile_sorted(&means, q))).collect(),
            pooled_mean: mean(pooled),
            pooled_quantiles: SUMMARY_QUANTILES.iter().map(|&q| (q, quantile_sorted(pooled, q))).collect(),
            under,
            auc: curve_auc(thresholds, &curve),
            curve,
        }
    }
}
