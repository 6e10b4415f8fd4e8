//! `report` stage: renders an `evaluate` stage's `evaluation.json` as `pairs.csv`,
//! `summary.json` and a self-contained `report.html` ([`crate::report`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::augment::table::{FAILURES_CSV, POSES_CSV};
use crate::eval::EvaluationResult;
use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::stage::history::{COMPARISON_JSON, HISTORY_JSONL};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;
use crate::report::{PAIRS_CSV, REPORT_HTML, SUMMARY_JSON};

fn default_input() -> PathBuf {
    PathBuf::from(super::evaluate::DEFAULT_OUT)
}
fn default_true() -> bool {
    true
}
fn default_out() -> PathBuf {
    PathBuf::from("report")
}

/// Parameters of a `report` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportSpec {
    /// Stage name (default `report`).
    #[serde(default)]
    pub name: Option<String>,
    /// The evaluation result, an earlier stage's output or absolute (default `evaluation.json`).
    #[serde(default = "default_input")]
    pub input: PathBuf,
    /// Render the evaluation in `input` (default true; false for an augment-only report).
    #[serde(default = "default_true")]
    pub evaluation: bool,
    /// Folders of augment stages (their `out`) to add as sections: metrics, distributions,
    /// pose strips, failures.
    #[serde(default)]
    pub augment: Vec<PathBuf>,
    /// Output folders of train stages (holding `train_log.csv`) to add as a training section:
    /// test error and validation loss against training pairs, one line per run.
    #[serde(default)]
    pub training: Vec<PathBuf>,
    /// Add the training runs' wall and CPU times (the table's minutes, test error against CPU
    /// minutes). Off by default: times differ between identical runs, and with them the report.
    #[serde(default)]
    pub timings: bool,
    /// Output folder of a `history` stage: a trend section (each metric over the recorded runs,
    /// the last run against the previous one and the best, the regressions) under the title.
    #[serde(default)]
    pub history: Option<PathBuf>,
    /// Output folder, relative to the run folder (default `report`).
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

impl ReportSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<ReportStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "report".into());
        if !is_inside_relative(&self.out) {
            return Err(PipelineError::InvalidStage {
                stage: name,
                message: format!("out {:?} must be a relative path inside the run folder", self.out),
            });
        }
        Ok(ReportStage { name, spec: self })
    }
}

/// A validated `report` stage.
#[derive(Debug, Clone)]
pub struct ReportStage {
    name: String,
    spec: ReportSpec,
}

impl ReportStage {
    /// The trend section from a history stage's output folder.
    fn trend(&self, dir: &std::path::Path) -> Result<String, PipelineError> {
        let fail = |e: String| PipelineError::stage(&self.name, e);
        let records =
            crate::report::history::read_history(&dir.join(HISTORY_JSONL)).map_err(|e| fail(e.to_string()))?;
        let p = dir.join(COMPARISON_JSON);
        let text = std::fs::read_to_string(&p).map_err(|e| PipelineError::io(&p, e))?;
        let comparison = serde_json::from_str(&text).map_err(|e| fail(format!("{}: {e}", p.display())))?;
        let trend = crate::report::history::Trend { records, comparison };
        crate::report::history::trend_section(&trend).map_err(|e| fail(e.to_string()))
    }
}

impl Stage for ReportStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "report"
    }
    fn params(&self) -> serde_json::Value {
        let mut p = serde_json::json!({ "input": slash_path(&self.spec.input), "out": slash_path(&self.spec.out) });
        // Keys only when used: reports written before these keys keep their cache keys.
        if !self.spec.evaluation {
            p["evaluation"] = false.into();
        }
        if !self.spec.augment.is_empty() {
            p["augment"] = self.spec.augment.iter().map(|a| slash_path(a)).collect::<Vec<_>>().into();
        }
        if !self.spec.training.is_empty() {
            p["training"] = self.spec.training.iter().map(|a| slash_path(a)).collect::<Vec<_>>().into();
        }
        if let Some(h) = &self.spec.history {
            p["history"] = slash_path(h).into();
        }
        if self.spec.timings {
            p["timings"] = true.into();
        }
        p
    }
    fn inputs(&self) -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = self.spec.evaluation.then(|| self.spec.input.clone()).into_iter().collect();
        // The tables, not every pose: they name the poses, and hashing thousands of meshes to key a
        // report would cost more than drawing it.
        v.extend(self.spec.augment.iter().flat_map(|a| [a.join(POSES_CSV), a.join(FAILURES_CSV)]));
        v.extend(self.spec.training.iter().map(|t| t.join(crate::train::LOG_FILE)));
        v.extend(self.spec.history.iter().flat_map(|h| [h.join(HISTORY_JSONL), h.join(COMPARISON_JSON)]));
        v
    }
    fn outputs(&self) -> Vec<PathBuf> {
        let files: &[&str] =
            if self.spec.evaluation { &[PAIRS_CSV, SUMMARY_JSON, REPORT_HTML] } else { &[REPORT_HTML] };
        files.iter().map(|f| self.spec.out.join(f)).collect()
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let result = if self.spec.evaluation {
            Some(
                EvaluationResult::read_json(&ctx.path(&self.spec.input))
                    .map_err(|e| PipelineError::stage(&self.name, e))?,
            )
        } else {
            None
        };
        let augments = self
            .spec
            .augment
            .iter()
            .map(|a| crate::report::augment::read_augment(&ctx.path(a), &slash_path(a)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        let training = self
            .spec
            .training
            .iter()
            .map(|t| crate::report::training::read_training(&ctx.path(t), &slash_path(t), self.spec.timings))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        let sections =
            crate::report::extra_sections(&training, &augments).map_err(|e| PipelineError::stage(&self.name, e))?;
        let lead = match &self.spec.history {
            Some(h) => vec![self.trend(&ctx.path(h))?],
            None => Vec::new(),
        };
        let files = crate::report::write_report_sections(result.as_ref(), &lead, &sections, &ctx.path(&self.spec.out))
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        tracing::info!("report: {}", files.html.display());
        Ok(StageReport {
            summary: serde_json::json!({
                "methods": result.as_ref().map(|r| r.methods.len()),
                "failures": result.as_ref().map(|r| r.failures.len()),
                "augment_sections": augments.len(),
                "training_runs": training.len(),
                "html": slash_path(&self.spec.out.join(REPORT_HTML)),
            })
            .into(),
            ..Default::default()
        })
    }
}
