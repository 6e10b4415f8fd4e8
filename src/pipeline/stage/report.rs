//! `report` stage: renders an `evaluate` stage's `evaluation.json` as `pairs.csv`,
//! `summary.json` and a self-contained `report.html` ([`crate::report`]).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::eval::EvaluationResult;
use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;
use crate::report::{PAIRS_CSV, REPORT_HTML, SUMMARY_JSON};

fn default_input() -> PathBuf {
    PathBuf::from(super::evaluate::DEFAULT_OUT)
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
    /// The evaluation result, relative to the run folder or absolute (default `evaluation.json`).
    #[serde(default = "default_input")]
    pub input: PathBuf,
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

impl Stage for ReportStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "report"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({ "input": slash_path(&self.spec.input), "out": slash_path(&self.spec.out) })
    }
    fn inputs(&self) -> Vec<PathBuf> {
        vec![self.spec.input.clone()]
    }
    fn outputs(&self) -> Vec<PathBuf> {
        [PAIRS_CSV, SUMMARY_JSON, REPORT_HTML].iter().map(|f| self.spec.out.join(f)).collect()
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let result = EvaluationResult::read_json(&ctx.path(&self.spec.input))
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        let files = crate::report::write_report(&result, &ctx.path(&self.spec.out))
            .map_err(|e| PipelineError::stage(&self.name, e))?;
        tracing::info!("report: {}", files.html.display());
        Ok(StageReport {
            summary: serde_json::json!({
                "methods": result.methods.len(),
                "failures": result.failures.len(),
                "html": slash_path(&self.spec.out.join(REPORT_HTML)),
            }),
            ..Default::default()
        })
    }
}
