//! Benchmark history: one [`RunRecord`] per run of a benchmark pipeline (appended to a JSON-lines
//! file the pipeline names), the comparison of a run with an earlier one ([`compare`]) and its
//! regressions, and the report's trend section ([`trend_section`]).
//!
//! A record keeps per method the mean error, the fractions under the report thresholds, the AUC,
//! the keypoint score (fraction within [`KEYPOINT_THRESHOLD`], keypoint ground truth only) and
//! every pair's mean error, so the next night can say which pairs moved.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::eval::config::GroundTruthConfig;
use crate::eval::run::EvaluationResult;
use crate::eval::summary::AtThreshold;

use super::error::ReportError;
use super::html::escape;
use super::plots::{line_plot_svg, Line, PlotSpec};

/// Format tag of a record (bumped when a field changes meaning).
pub const RECORD_FORMAT: &str = "neuromorph-benchmark-record/1";
/// The SHREC'20 measure: a keypoint counts as found within this geodesic error (√area units).
pub const KEYPOINT_THRESHOLD: f64 = 0.25;
/// Pairs listed per regressed metric.
pub const WORST_PAIRS: usize = 5;

/// One run of a benchmark.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// [`RECORD_FORMAT`].
    pub format: String,
    /// The benchmark (pipeline name).
    pub benchmark: String,
    /// Unique per run.
    pub run_id: String,
    /// When the record was made, UTC, RFC 3339.
    pub date: String,
    /// Tool and version.
    pub tool_version: String,
    /// Git commit the binary was built from (`unknown` outside a checkout).
    pub git_commit: String,
    /// Whether that checkout had uncommitted changes (`true`, `false` or `unknown`).
    pub git_dirty: String,
    /// The binary's code identity (blake3 over its sources, compiler and CPU features; empty in
    /// records made before it was kept).
    #[serde(default)]
    pub code: String,
    /// blake3 over every stage's kind, parameters and seed: same value, same configuration.
    pub config_hash: String,
    /// Data read from outside the run folder: folder → number of files and a blake3 over their
    /// names and hashes.
    pub inputs: BTreeMap<String, DataHash>,
    /// Where it ran.
    pub machine: Machine,
    /// The run's stages.
    pub stages: Vec<StageTime>,
    /// One entry per evaluation the run recorded.
    pub evaluations: Vec<EvaluationRecord>,
}

/// Hash of the files of one input folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DataHash {
    /// Number of files.
    pub files: usize,
    /// blake3 over `path\0blake3\n` of each file, in path order.
    pub blake3: String,
}

/// The machine a run was made on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// CPU model name.
    pub cpu: String,
    /// Logical CPUs of the machine.
    pub logical_cpus: usize,
    /// Worker threads the run used.
    pub threads: usize,
    /// Operating system and architecture.
    pub os: String,
}

/// One stage of a recorded run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTime {
    /// Stage name.
    pub name: String,
    /// Stage kind.
    pub kind: String,
    /// Wall time of the run that produced its outputs, seconds.
    pub wall_s: f64,
    /// True when this run found it up to date (its `wall_s` is then an earlier run's).
    pub cached: bool,
}

/// The metrics of one evaluation file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRecord {
    /// The evaluation file, as declared (relative to the run folder).
    pub file: String,
    /// Ground-truth kind (`template`, `keypoints`, …).
    pub ground_truth: String,
    /// Per method, in the evaluation's order.
    pub methods: Vec<MethodRecord>,
}

/// One method's metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodRecord {
    /// Method label.
    pub label: String,
    /// Pairs scored.
    pub n_pairs: usize,
    /// Pairs that failed.
    pub n_failed: usize,
    /// Mean over pairs of the per-pair mean geodesic error (√area units).
    pub mean_error: f64,
    /// Fractions of points under the report thresholds.
    pub under: Vec<AtThreshold>,
    /// Normalised area under the cumulative curve.
    pub auc: f64,
    /// Fraction of keypoints within [`KEYPOINT_THRESHOLD`] (keypoint ground truth only).
    #[serde(default)]
    pub keypoint_score: Option<f64>,
    /// Per pair (`source→target`): mean error.
    pub pairs: BTreeMap<String, f64>,
}

impl MethodRecord {
    /// The named metric ([`Metric`]), if this record has it.
    pub fn metric(&self, m: &Metric) -> Option<f64> {
        match m {
            Metric::MeanError => Some(self.mean_error),
            Metric::Auc => Some(self.auc),
            Metric::KeypointScore => self.keypoint_score,
            Metric::Under(t) => self.under.iter().find(|u| (u.threshold - t).abs() < 1e-12).map(|u| u.fraction),
            Metric::FailedPairs => Some(self.n_failed as f64),
        }
    }
}

/// The name of a pair in records.
pub fn pair_key(source: &str, target: &str) -> String {
    format!("{source}→{target}")
}

/// The metrics of `result` (an evaluation stage's output, declared as `file`).
pub fn evaluation_record(result: &EvaluationResult, file: &str) -> EvaluationRecord {
    let ground_truth = match &result.config.ground_truth {
        GroundTruthConfig::Template { .. } => "template",
        GroundTruthConfig::SharedTopology => "shared_topology",
        GroundTruthConfig::DenseMaps { .. } => "dense_maps",
        GroundTruthConfig::Keypoints { .. } => "keypoints",
    };
    let keypoints = ground_truth == "keypoints";
    let methods = result
        .methods
        .iter()
        .map(|m| {
            let s = &m.summary;
            let keypoint_score =
                keypoints.then(|| fraction_within(&result.thresholds, &s.curve, &s.under, KEYPOINT_THRESHOLD));
            MethodRecord {
                label: m.label.clone(),
                n_pairs: s.n_pairs,
                n_failed: s.n_failed,
                mean_error: s.mean_error,
                under: s.under.clone(),
                auc: s.auc,
                keypoint_score,
                pairs: m.pairs.iter().map(|p| (pair_key(&p.source, &p.target), p.stats.mean)).collect(),
            }
        })
        .collect();
    EvaluationRecord { file: file.to_string(), ground_truth: ground_truth.into(), methods }
}

/// Fraction of points within `t`: a reported threshold when it is one, else the cumulative
/// curve at the largest threshold not above `t` (NaN when the curve does not reach `t`).
pub fn fraction_within(thresholds: &[f64], curve: &[f64], under: &[AtThreshold], t: f64) -> f64 {
    if let Some(u) = under.iter().find(|u| (u.threshold - t).abs() < 1e-12) {
        return u.fraction;
    }
    match thresholds.iter().rposition(|&x| x <= t + 1e-12) {
        Some(i) if thresholds.last().is_some_and(|&l| l >= t - 1e-12) => curve.get(i).copied().unwrap_or(f64::NAN),
        _ => f64::NAN,
    }
}

/// A metric of a method, and which direction is better.
#[derive(Debug, Clone, PartialEq)]
pub enum Metric {
    /// Mean geodesic error (lower is better; compared relatively).
    MeanError,
    /// Fraction under a threshold (higher is better).
    Under(f64),
    /// AUC of the cumulative curve (higher is better).
    Auc,
    /// Fraction of keypoints within 0.25 (higher is better).
    KeypointScore,
    /// Number of failed pairs (lower is better).
    FailedPairs,
}

impl Metric {
    /// The name used in comparisons and tables.
    pub fn name(&self) -> String {
        match self {
            Self::MeanError => "mean_error".into(),
            Self::Under(t) => format!("under_{t}"),
            Self::Auc => "auc".into(),
            Self::KeypointScore => "keypoint_score".into(),
            Self::FailedPairs => "failed_pairs".into(),
        }
    }
    fn higher_is_better(&self) -> bool {
        matches!(self, Self::Under(_) | Self::Auc | Self::KeypointScore)
    }
}

/// When a change counts as a regression (`regression = { … }` of the history stage).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Mean error up by more than this fraction of the earlier value (0.02: 2 %).
    pub mean_error_rel: f64,
    /// Any pair's mean error up by more than this (√area units; 0.02 is 2 in the report's ×100).
    pub pair_mean_error_abs: f64,
    /// A fraction under a report threshold down by more than this (0.02: 2 points).
    pub under_abs: f64,
    /// AUC down by more than this.
    pub auc_abs: f64,
    /// Keypoint score down by more than this.
    pub keypoint_score_abs: f64,
    /// More failed pairs than the earlier run (always a regression when true).
    pub failed_pairs: bool,
    /// Compare with the `previous` record (default) or the `best` one (lowest mean error of each
    /// method).
    pub against: Against,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            mean_error_rel: 0.02,
            pair_mean_error_abs: 0.02,
            under_abs: 0.02,
            auc_abs: 0.02,
            keypoint_score_abs: 0.02,
            failed_pairs: true,
            against: Against::Previous,
        }
    }
}

/// Which earlier record a run is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Against {
    /// The record just before.
    #[default]
    Previous,
    /// Per method, the record with its lowest mean error.
    Best,
}

/// One metric of one method, before and after.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricChange {
    /// Evaluation file.
    pub evaluation: String,
    /// Method label.
    pub method: String,
    /// [`Metric::name`].
    pub metric: String,
    /// Earlier value (`None`: the earlier run did not have it).
    pub before: Option<f64>,
    /// This run's value (`None`: this run does not have it).
    pub after: Option<f64>,
    /// True when the change crosses its threshold in the bad direction.
    pub regressed: bool,
}

/// A pair whose mean error moved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairChange {
    /// `source→target`.
    pub pair: String,
    /// Earlier mean error.
    pub before: f64,
    /// This run's mean error.
    pub after: f64,
}

/// The comparison of a run with an earlier one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// `previous` or `best`.
    pub against: Against,
    /// The earlier run (`None`: the first record of this benchmark, nothing to compare with).
    pub baseline: Option<RecordRef>,
    /// This run.
    pub current: RecordRef,
    /// Every compared metric.
    pub metrics: Vec<MetricChange>,
    /// Per method (`evaluation`/`label`), the pairs that moved most, worst first.
    pub worst_pairs: BTreeMap<String, Vec<PairChange>>,
    /// True when some metric regressed.
    pub regressed: bool,
}

impl Comparison {
    /// The regressed metrics.
    pub fn regressions(&self) -> impl Iterator<Item = &MetricChange> {
        self.metrics.iter().filter(|m| m.regressed)
    }

    /// One line per regression, naming the metric, the change and the worst pairs.
    pub fn regression_lines(&self) -> Vec<String> {
        let mut named = std::collections::BTreeSet::new();
        self.regressions()
            .map(|m| {
                let mut l = format!(
                    "{} [{}] {}: {} → {}",
                    m.method,
                    m.evaluation,
                    m.metric,
                    fmt_value(m.before),
                    fmt_value(m.after)
                );
                if let (Some(b), Some(a)) = (m.before, m.after) {
                    if m.metric == Metric::MeanError.name() && b != 0.0 {
                        let _ = write!(l, " ({:+.1} %)", 100.0 * (a - b) / b);
                    }
                }
                // The worst pairs once per method, on its first regression.
                let key = method_key(&m.evaluation, &m.method);
                if let Some(w) = self.worst_pairs.get(&key).filter(|_| named.insert(key.clone())) {
                    let pairs: Vec<String> =
                        w.iter().map(|p| format!("{} {:+.4}", p.pair, p.after - p.before)).collect();
                    if !pairs.is_empty() {
                        let _ = write!(l, "; worst pairs: {}", pairs.join(", "));
                    }
                }
                l
            })
            .collect()
    }
}

fn fmt_value(v: Option<f64>) -> String {
    v.map_or_else(|| "absent".into(), |v| format!("{v:.4}"))
}

fn method_key(evaluation: &str, method: &str) -> String {
    format!("{evaluation}/{method}")
}

/// Who a compared run is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordRef {
    /// Run id.
    pub run_id: String,
    /// Date.
    pub date: String,
    /// Git commit.
    pub git_commit: String,
}

impl RecordRef {
    /// Of a record.
    pub fn of(r: &RunRecord) -> Self {
        Self { run_id: r.run_id.clone(), date: r.date.clone(), git_commit: r.git_commit.clone() }
    }
}

/// Compares `current` with the earlier records `history` (oldest first, same benchmark) as
/// `thresholds` says: with the last one (`previous`), or per method with its best one.
pub fn compare(current: &RunRecord, history: &[RunRecord], thresholds: &Thresholds) -> Comparison {
    let baseline_of = |ev: &str, method: &str| -> Option<&RunRecord> {
        match thresholds.against {
            Against::Previous => history.last(),
            Against::Best => history
                .iter()
                .filter_map(|r| Some((r, find(r, ev, method)?.mean_error)))
                .filter(|(_, e)| e.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(r, _)| r),
        }
    };
    let mut metrics = Vec::new();
    let mut worst_pairs = BTreeMap::new();
    for ev in &current.evaluations {
        for m in &ev.methods {
            let Some(base) = baseline_of(&ev.file, &m.label) else { continue };
            let Some(b) = find(base, &ev.file, &m.label) else {
                metrics.push(MetricChange {
                    evaluation: ev.file.clone(),
                    method: m.label.clone(),
                    metric: "new_method".into(),
                    before: None,
                    after: Some(m.mean_error),
                    regressed: false,
                });
                continue;
            };
            let mut list = vec![Metric::MeanError];
            list.extend(m.under.iter().map(|u| Metric::Under(u.threshold)));
            list.extend([Metric::Auc, Metric::KeypointScore, Metric::FailedPairs]);
            for metric in list {
                let (before, after) = (b.metric(&metric), m.metric(&metric));
                if before.is_none() && after.is_none() {
                    continue;
                }
                let regressed = match (before, after) {
                    (Some(x), Some(y)) => crosses(&metric, x, y, thresholds),
                    (Some(_), None) => true,
                    _ => false,
                };
                metrics.push(MetricChange {
                    evaluation: ev.file.clone(),
                    method: m.label.clone(),
                    metric: metric.name(),
                    before,
                    after,
                    regressed,
                });
            }
            let mut moved: Vec<PairChange> = m
                .pairs
                .iter()
                .filter_map(|(k, &after)| Some(PairChange { pair: k.clone(), before: *b.pairs.get(k)?, after }))
                .filter(|p| p.after > p.before)
                .collect();
            moved.sort_by(|x, y| {
                (y.after - y.before).total_cmp(&(x.after - x.before)).then_with(|| x.pair.cmp(&y.pair))
            });
            let over = moved.iter().filter(|p| p.after - p.before > thresholds.pair_mean_error_abs).count();
            metrics.push(MetricChange {
                evaluation: ev.file.clone(),
                method: m.label.clone(),
                metric: format!("pairs_up_by_more_than_{}", thresholds.pair_mean_error_abs),
                before: Some(0.0),
                after: Some(over as f64),
                regressed: over > 0,
            });
            moved.truncate(WORST_PAIRS);
            worst_pairs.insert(method_key(&ev.file, &m.label), moved);
        }
    }
    // A method the baseline had and this run lacks.
    if let Some(prev) = history.last().filter(|_| thresholds.against == Against::Previous) {
        for ev in &prev.evaluations {
            for m in &ev.methods {
                if find(current, &ev.file, &m.label).is_none() {
                    metrics.push(MetricChange {
                        evaluation: ev.file.clone(),
                        method: m.label.clone(),
                        metric: "method_missing".into(),
                        before: Some(m.mean_error),
                        after: None,
                        regressed: true,
                    });
                }
            }
        }
    }
    let baseline = match thresholds.against {
        Against::Previous => history.last().map(RecordRef::of),
        Against::Best => current
            .evaluations
            .iter()
            .flat_map(|e| e.methods.iter().map(move |m| (e, m)))
            .find_map(|(e, m)| baseline_of(&e.file, &m.label))
            .map(RecordRef::of),
    };
    let regressed = metrics.iter().any(|m| m.regressed);
    Comparison {
        against: thresholds.against,
        baseline,
        current: RecordRef::of(current),
        metrics,
        worst_pairs,
        regressed,
    }
}

fn crosses(metric: &Metric, before: f64, after: f64, t: &Thresholds) -> bool {
    if !after.is_finite() {
        return before.is_finite();
    }
    if !before.is_finite() {
        return false;
    }
    let worse = if metric.higher_is_better() { before - after } else { after - before };
    match metric {
        Metric::MeanError => worse > t.mean_error_rel * before.abs(),
        Metric::Under(_) => worse > t.under_abs,
        Metric::Auc => worse > t.auc_abs,
        Metric::KeypointScore => worse > t.keypoint_score_abs,
        Metric::FailedPairs => t.failed_pairs && worse > 0.0,
    }
}

fn find<'a>(r: &'a RunRecord, evaluation: &str, method: &str) -> Option<&'a MethodRecord> {
    r.evaluations.iter().find(|e| e.file == evaluation)?.methods.iter().find(|m| m.label == method)
}

/// Reads a history file (JSON lines; blank lines skipped). A line that does not parse is an
/// error naming the file and the line.
pub fn read_history(path: &Path) -> Result<Vec<RunRecord>, ReportError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(ReportError::io(path, e)),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .map_err(|e| ReportError::Result(format!("{}:{}: not a benchmark record: {e}", path.display(), i + 1)))
        })
        .collect()
}

/// The records and the comparison the trend section draws.
#[derive(Debug, Clone)]
pub struct Trend {
    /// The benchmark's records, oldest first, this run last.
    pub records: Vec<RunRecord>,
    /// This run against the earlier one.
    pub comparison: Comparison,
}

/// The trend section: per evaluation, the mean error and the first reported fraction (or the
/// keypoint score) of each method over the recorded runs; a table of the last run against the
/// previous one and the best; the regressions with their worst pairs.
pub fn trend_section(t: &Trend) -> Result<String, ReportError> {
    let mut h = String::new();
    let n = t.records.len();
    h.push_str("<section id=\"trend\"><h2>Trend</h2>");
    let _ = write!(
        h,
        "<p class=\"note\">{n} recorded run{} of this benchmark; the last on {} (commit {}).</p>",
        if n == 1 { "" } else { "s" },
        escape(&t.comparison.current.date),
        escape(short(&t.comparison.current.git_commit)),
    );
    match (&t.comparison.baseline, t.comparison.regressed) {
        (None, _) => h.push_str("<p>First record: nothing to compare with yet.</p>"),
        (Some(b), false) => {
            let _ = write!(
                h,
                "<p><b>No regression</b> against the {} run ({}).</p>",
                against_name(t.comparison.against),
                escape(&b.date)
            );
        }
        (Some(b), true) => {
            let _ = write!(
                h,
                "<p style=\"color:#b00\"><b>Regressed</b> against the {} run ({}):</p><ul>",
                against_name(t.comparison.against),
                escape(&b.date)
            );
            for l in t.comparison.regression_lines() {
                let _ = write!(h, "<li>{}</li>", escape(&l));
            }
            h.push_str("</ul>");
        }
    }
    let Some(last) = t.records.last() else {
        h.push_str("</section>");
        return Ok(h);
    };
    for ev in &last.evaluations {
        let _ = write!(h, "<h3>{}</h3><div class=\"row\">", escape(&ev.file));
        // Every recorded metric: the mean error, the fraction under each report threshold, the
        // AUC and, for keypoints, the keypoint score.
        let mut plots = vec![(Metric::MeanError, "mean geodesic error ×100".to_string())];
        if let Some(m) = ev.methods.first() {
            plots.extend(
                m.under.iter().map(|u| (Metric::Under(u.threshold), format!("points within {} (%)", u.threshold))),
            );
        }
        plots.push((Metric::Auc, "AUC of the cumulative curve (%)".to_string()));
        if ev.ground_truth == "keypoints" {
            plots.push((Metric::KeypointScore, format!("keypoints within {KEYPOINT_THRESHOLD} (%)")));
        }
        for (metric, y_label) in plots {
            let lines: Vec<Line> = ev
                .methods
                .iter()
                .map(|m| Line {
                    label: m.label.clone(),
                    points: t
                        .records
                        .iter()
                        .enumerate()
                        .filter_map(|(i, r)| {
                            Some(((i + 1) as f64, 100.0 * find(r, &ev.file, &m.label)?.metric(&metric)?))
                        })
                        .filter(|p| p.1.is_finite())
                        .collect(),
                })
                .filter(|l| !l.points.is_empty())
                .collect();
            if lines.is_empty() {
                continue;
            }
            let y1 = lines.iter().flat_map(|l| l.points.iter().map(|p| p.1)).fold(0.0f64, f64::max);
            let spec = PlotSpec {
                title: match &metric {
                    Metric::MeanError => "Mean error over runs".to_string(),
                    Metric::Under(t) => format!("Within {t} over runs"),
                    Metric::Auc => "AUC over runs".to_string(),
                    Metric::KeypointScore => "Keypoint score over runs".to_string(),
                    Metric::FailedPairs => "Failed pairs over runs".to_string(),
                },
                x_label: "run (oldest first)".into(),
                y_label,
                x_range: (0.5, n as f64 + 0.5),
                y_range: (0.0, if metric == Metric::MeanError { y1 * 1.1 } else { 100.0 }),
                size: (420, 300),
                markers: true,
            };
            let _ = write!(h, "<figure>{}</figure>", line_plot_svg(&spec, &lines)?);
        }
        h.push_str("</div>");
        h.push_str(
            "<table><tr><th class=\"l\">method</th><th>last ×100</th><th>previous ×100</th><th>Δ</th>\
             <th>best ×100</th><th class=\"l\">best run</th></tr>",
        );
        for m in &ev.methods {
            let prev = t.records.len().checked_sub(2).and_then(|i| find(&t.records[i], &ev.file, &m.label));
            let best = t
                .records
                .iter()
                .filter_map(|r| Some((r, find(r, &ev.file, &m.label)?.mean_error)))
                .filter(|(_, e)| e.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let cell = |v: Option<f64>| v.map_or_else(|| "–".to_string(), |v| format!("{:.2}", 100.0 * v));
            let delta =
                prev.map_or_else(|| "–".to_string(), |p| format!("{:+.2}", 100.0 * (m.mean_error - p.mean_error)));
            let _ = write!(
                h,
                "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{delta}</td><td>{}</td><td class=\"l\">{}</td></tr>",
                escape(&m.label),
                cell(Some(m.mean_error)),
                cell(prev.map(|p| p.mean_error)),
                cell(best.map(|b| b.1)),
                best.map_or_else(String::new, |b| escape(&b.0.date)),
            );
        }
        h.push_str("</table>");
    }
    h.push_str(
        "<table><tr><th class=\"l\">run</th><th class=\"l\">date</th><th class=\"l\">commit</th><th>wall s</th></tr>",
    );
    for (i, r) in t.records.iter().enumerate() {
        let wall: f64 = r.stages.iter().filter(|s| !s.cached).map(|s| s.wall_s).sum();
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}{}</td><td>{wall:.1}</td></tr>",
            i + 1,
            escape(&r.date),
            escape(short(&r.git_commit)),
            if r.git_dirty == "true" { " (modified)" } else { "" },
        );
    }
    h.push_str("</table></section>");
    Ok(h)
}

fn against_name(a: Against) -> &'static str {
    match a {
        Against::Previous => "previous",
        Against::Best => "best",
    }
}

fn short(commit: &str) -> &str {
    commit.get(..12).unwrap_or(commit)
}

impl RunRecord {
    /// A record of `evaluations` alone (no run metadata): what `neuromorph compare` builds from
    /// two run folders.
    pub fn of_evaluations(benchmark: &str, run_id: &str, evaluations: Vec<EvaluationRecord>) -> Self {
        Self {
            format: RECORD_FORMAT.into(),
            benchmark: benchmark.into(),
            run_id: run_id.into(),
            date: String::new(),
            tool_version: String::new(),
            code: String::new(),
            git_commit: String::new(),
            git_dirty: String::new(),
            config_hash: String::new(),
            inputs: BTreeMap::new(),
            machine: Machine { cpu: String::new(), logical_cpus: 0, threads: 0, os: String::new() },
            stages: Vec::new(),
            evaluations,
        }
    }
}

/// The comparison as a table: one row per method and metric (`before`, `after`, `Δ`, and `!`
/// where it regressed), then the regressions.
pub fn comparison_table(c: &Comparison, before: &str, after: &str) -> String {
    let mut o = String::new();
    let w = c.metrics.iter().map(|m| m.method.len()).max().unwrap_or(6).max(6);
    let _ = writeln!(o, "{:<w$}  {:<28}  {:>10}  {:>10}  {:>10}", "method", "metric", before, after, "change");
    let mut last_eval = "";
    for m in &c.metrics {
        if m.evaluation != last_eval {
            let _ = writeln!(o, "[{}]", m.evaluation);
            last_eval = &m.evaluation;
        }
        let delta = match (m.before, m.after) {
            (Some(b), Some(a)) => format!("{:+.4}", a - b),
            _ => "–".into(),
        };
        let _ = writeln!(
            o,
            "{:<w$}  {:<28}  {:>10}  {:>10}  {:>10}{}",
            m.method,
            m.metric,
            fmt_value(m.before),
            fmt_value(m.after),
            delta,
            if m.regressed { "  REGRESSED" } else { "" }
        );
    }
    let lines = c.regression_lines();
    if lines.is_empty() {
        o.push_str("no regression\n");
    } else {
        let _ = writeln!(o, "{} regression{}:", lines.len(), if lines.len() == 1 { "" } else { "s" });
        for l in lines {
            let _ = writeln!(o, "  {l}");
        }
    }
    o
}

/// One method's cumulative curve, for the comparison page.
#[derive(Debug, Clone)]
pub struct NamedCurve {
    /// Legend label (`A: method`).
    pub label: String,
    /// Thresholds.
    pub thresholds: Vec<f64>,
    /// Fraction of points under each threshold.
    pub curve: Vec<f64>,
}

/// The comparison page: the table, the regressions, and per evaluation the cumulative curves of
/// both runs' methods on one plot.
pub fn comparison_html(
    title: &str,
    c: &Comparison,
    before: &str,
    after: &str,
    curves: &[(String, Vec<NamedCurve>)],
) -> Result<String, ReportError> {
    let mut body = String::new();
    let _ = write!(body, "<section id=\"comparison\"><p class=\"note\">{} → {}</p>", escape(before), escape(after));
    if c.regressed {
        body.push_str("<p style=\"color:#b00\"><b>Regressed:</b></p><ul>");
        for l in c.regression_lines() {
            let _ = write!(body, "<li>{}</li>", escape(&l));
        }
        body.push_str("</ul>");
    } else {
        body.push_str("<p><b>No regression.</b></p>");
    }
    body.push_str("<table><tr><th class=\"l\">evaluation</th><th class=\"l\">method</th><th class=\"l\">metric</th>");
    let _ = write!(body, "<th>{}</th><th>{}</th><th>change</th></tr>", escape(before), escape(after));
    for m in &c.metrics {
        let delta = match (m.before, m.after) {
            (Some(b), Some(a)) => format!("{:+.4}", a - b),
            _ => "–".into(),
        };
        let style = if m.regressed { " style=\"color:#b00;font-weight:bold\"" } else { "" };
        let _ = write!(
            body,
            "<tr{style}><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{delta}</td></tr>",
            escape(&m.evaluation),
            escape(&m.method),
            escape(&m.metric),
            fmt_value(m.before),
            fmt_value(m.after),
        );
    }
    body.push_str("</table></section><section id=\"comparison-curves\"><h2>Cumulative curves</h2><div class=\"row\">");
    for (evaluation, list) in curves {
        let lines: Vec<Line> = list
            .iter()
            .map(|n| Line {
                label: n.label.clone(),
                points: n.thresholds.iter().zip(&n.curve).map(|(&t, &f)| (t, 100.0 * f)).collect(),
            })
            .collect();
        let x1 = list.iter().flat_map(|n| n.thresholds.last().copied()).fold(0.0f64, f64::max);
        let spec = PlotSpec {
            title: evaluation.clone(),
            x_label: "geodesic error (√area)".into(),
            y_label: "% of points".into(),
            x_range: (0.0, x1),
            y_range: (0.0, 100.0),
            size: (640, 420),
            markers: false,
        };
        let _ = write!(body, "<figure>{}</figure>", line_plot_svg(&spec, &lines)?);
    }
    body.push_str("</div></section>");
    Ok(super::html::sections_page(title, &[body]))
}
