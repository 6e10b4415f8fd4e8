//! `scan` stage: per-file statistics of a mesh folder (an earlier stage's output or outside
//! data), written as a CSV or JSON report. Unreadable files are rows of the report, not stage
//! failures; the stage fails only when no file at all could be read.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::pipeline::hash::{is_inside_relative, slash_path};
use crate::pipeline::scan::{scan, write_report, ReportFormat, ScanOptions};
use crate::pipeline::stage::{Stage, StageContext, StageReport};
use crate::pipeline::PipelineError;

fn default_dir() -> PathBuf {
    PathBuf::from("shapes")
}
fn default_out() -> PathBuf {
    PathBuf::from("scan.csv")
}

/// Parameters of a `scan` stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanSpec {
    /// Stage name (default `scan`).
    #[serde(default)]
    pub name: Option<String>,
    /// Folder to scan: an earlier stage's output, data beside the pipeline file, or absolute (default `shapes`).
    #[serde(default = "default_dir")]
    pub dir: PathBuf,
    /// Globs on the path relative to `dir`; empty: `.off`, `.obj`, `.ply` files.
    #[serde(default)]
    pub patterns: Vec<String>,
    /// Report file, relative to the run folder; `.csv` or `.json` (default `scan.csv`).
    #[serde(default = "default_out")]
    pub out: PathBuf,
}

impl ScanSpec {
    /// Validates the parameters into a stage.
    pub fn build(self) -> Result<ScanStage, PipelineError> {
        let name = self.name.clone().unwrap_or_else(|| "scan".into());
        let invalid = |message: String| PipelineError::InvalidStage { stage: name.clone(), message };
        if !is_inside_relative(&self.out) {
            return Err(invalid(format!("out {:?} must be a relative path inside the run folder", self.out)));
        }
        if ReportFormat::from_path(&self.out).is_none() {
            return Err(invalid(format!("out {:?} must end in .csv or .json", self.out)));
        }
        for p in &self.patterns {
            globset::Glob::new(p).map_err(|e| invalid(format!("pattern {p:?}: {e}")))?;
        }
        Ok(ScanStage { name, spec: self })
    }
}

/// A validated `scan` stage.
#[derive(Debug, Clone)]
pub struct ScanStage {
    name: String,
    spec: ScanSpec,
}

impl Stage for ScanStage {
    fn name(&self) -> &str {
        &self.name
    }
    fn kind(&self) -> &'static str {
        "scan"
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "dir": slash_path(&self.spec.dir),
            "patterns": self.spec.patterns,
            "out": slash_path(&self.spec.out),
        })
    }
    fn inputs(&self) -> Vec<PathBuf> {
        vec![self.spec.dir.clone()]
    }
    fn outputs(&self) -> Vec<PathBuf> {
        vec![self.spec.out.clone()]
    }

    fn run(&self, ctx: &StageContext) -> Result<StageReport, PipelineError> {
        let opts = ScanOptions { patterns: self.spec.patterns.clone() };
        let mut report = scan(&ctx.path(&self.spec.dir), &opts)?;
        // Record the folder as declared, so the report does not depend on where the run lives.
        report.root = self.spec.dir.clone();
        let n_ok = report.n_ok();
        if n_ok == 0 {
            return Err(PipelineError::stage(
                &self.name,
                format!("no mesh could be read in {} ({} matching files)", self.spec.dir.display(), report.rows.len()),
            ));
        }
        write_report(&ctx.path(&self.spec.out), &report)?;
        let failed: Vec<_> =
            report.failures().map(|(path, error)| serde_json::json!({ "path": path, "error": error })).collect();
        for (path, error) in report.failures() {
            tracing::warn!(stage = %self.name, "{path}: {error}");
        }
        Ok(StageReport {
            summary: serde_json::json!({ "files": report.rows.len(), "ok": n_ok, "failed": failed }).into(),
            ..Default::default()
        })
    }
}
