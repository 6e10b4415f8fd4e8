//! The machine-readable outputs: the per-pair CSV and the summary JSON.

use serde::Serialize;

use crate::eval::run::{EvaluationResult, InputHash, PairFailure};
use crate::eval::summary::MethodSummary;
use crate::eval::EvaluationConfig;

use super::error::ReportError;

/// The per-pair CSV (one row per method and pair): header, then rows, as bytes.
///
/// Columns: `method, source, target, n_points, n_unreachable, mean, median, p90, max,
/// under_<t>` for every reported threshold, `auc`. Errors in √area units.
pub fn pairs_csv(result: &EvaluationResult) -> Result<Vec<u8>, ReportError> {
    let csv_err = |e: csv::Error| ReportError::Result(format!("csv: {e}"));
    let mut w = csv::Writer::from_writer(Vec::new());
    let reported = &result.config.curve.report_thresholds;
    let mut header: Vec<String> =
        ["method", "source", "target", "n_points", "n_unreachable", "mean", "median", "p90", "max"]
            .map(String::from)
            .to_vec();
    header.extend(reported.iter().map(|t| format!("under_{t}")));
    header.push("auc".into());
    w.write_record(&header).map_err(csv_err)?;
    for m in &result.methods {
        for p in &m.pairs {
            let s = &p.stats;
            let mut row = vec![
                m.label.clone(),
                p.source.clone(),
                p.target.clone(),
                s.n_points.to_string(),
                s.n_unreachable.to_string(),
                num(s.mean),
                num(s.median),
                num(s.p90),
                num(s.max),
            ];
            row.extend(s.under.iter().map(|u| num(u.fraction)));
            row.push(num(s.auc));
            w.write_record(&row).map_err(csv_err)?;
        }
    }
    w.into_inner().map_err(|e| ReportError::Result(format!("csv: {e}")))
}

fn num(x: f64) -> String {
    // Shortest round-trip representation: the CSV loses nothing.
    format!("{x}")
}

/// The summary JSON document.
#[derive(Debug, Clone, Serialize)]
pub struct Summary<'a> {
    /// Format tag.
    pub format: &'static str,
    /// Configuration.
    pub config: &'a EvaluationConfig,
    /// blake3 of the configuration's JSON.
    pub config_hash: &'a str,
    /// Pairs per method (before failures).
    pub n_pairs: usize,
    /// Curve thresholds.
    pub thresholds: &'a [f64],
    /// Per method.
    pub methods: Vec<MethodEntry<'a>>,
    /// Failed (method, pair)s.
    pub failures: &'a [PairFailure],
    /// Per sequence.
    pub sequences: Vec<SequenceEntry<'a>>,
    /// Every file read, with blake3.
    pub inputs: &'a [InputHash],
}

/// One method in the summary.
#[derive(Debug, Clone, Serialize)]
pub struct MethodEntry<'a> {
    /// Label.
    pub label: &'a str,
    /// Mean geodesic error ×100 (the tables' unit).
    pub mean_error_x100: f64,
    /// The full summary.
    #[serde(flatten)]
    pub summary: &'a MethodSummary,
}

/// One sequence in the summary.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceEntry<'a> {
    /// Label.
    pub name: &'a str,
    /// Frames.
    pub n_frames: usize,
    /// Mean official conformal distortion over frames.
    pub mean_conformal_distortion: f64,
    /// Per frame.
    pub conformal_distortion: &'a [f64],
    /// Per frame.
    pub mips: &'a [f64],
    /// Per frame.
    pub volume_change: &'a [Option<f64>],
    /// Per frame (empty without a target).
    pub chamfer_to_target: &'a [f64],
}

/// The summary of `result`.
pub fn summary(result: &EvaluationResult) -> Summary<'_> {
    Summary {
        format: "neuromorph-evaluation-summary/1",
        config: &result.config,
        config_hash: &result.config_hash,
        n_pairs: result.config.pair_indices().len(),
        thresholds: &result.thresholds,
        methods: result
            .methods
            .iter()
            .map(|m| MethodEntry {
                label: &m.label,
                mean_error_x100: 100.0 * m.summary.mean_error,
                summary: &m.summary,
            })
            .collect(),
        failures: &result.failures,
        sequences: result
            .sequences
            .iter()
            .map(|s| SequenceEntry {
                name: &s.name,
                n_frames: s.conformal_distortion.len(),
                mean_conformal_distortion: s.mean_conformal_distortion,
                conformal_distortion: &s.conformal_distortion,
                mips: &s.mips,
                volume_change: &s.volume_change,
                chamfer_to_target: &s.chamfer_to_target,
            })
            .collect(),
        inputs: &result.inputs,
    }
}
