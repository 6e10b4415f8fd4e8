//! The pipeline file (TOML) as typed structs, exactly as written by the user. Unknown keys are
//! errors; [`crate::pipeline::Plan`] turns a parsed file into a validated plan.
//!
//! ```toml
//! [pipeline]
//! name = "demo"
//! seed = 42          # the one seed every random choice derives from
//! out = "out/demo"   # default run folder (overridden by `run --out`)
//!
//! [[stage]]
//! kind = "generate"
//! figure = "humanoid"
//! count = 8
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::pipeline::overrides::Override;
use crate::pipeline::stage::augment::AugmentSpec;
use crate::pipeline::stage::evaluate::EvaluateSpec;
use crate::pipeline::stage::generate::GenerateSpec;
use crate::pipeline::stage::history::HistorySpec;
use crate::pipeline::stage::keypoints::KeypointsSpec;
use crate::pipeline::stage::match_pairs::MatchSpec;
use crate::pipeline::stage::preprocess::PreprocessSpec;
use crate::pipeline::stage::refine::RefineSpec;
use crate::pipeline::stage::report::ReportSpec;
use crate::pipeline::stage::scan::ScanSpec;
use crate::pipeline::stage::train::TrainSpec;
use crate::pipeline::stage::Stage;
use crate::pipeline::PipelineError;

/// A whole pipeline file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    /// The `[pipeline]` table.
    pub pipeline: PipelineHeader,
    /// The `[[stage]]` tables, in run order.
    #[serde(default, rename = "stage")]
    pub stages: Vec<StageSpec>,
}

/// The `[pipeline]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineHeader {
    /// Pipeline name (recorded in the manifest).
    pub name: String,
    /// The one seed: every stage's seed is derived from it and the stage name.
    pub seed: u64,
    /// Default run folder (relative to the pipeline file's folder); `run --out` overrides it.
    #[serde(default)]
    pub out: Option<PathBuf>,
}

/// One `[[stage]]` table, selected by its `kind` key.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StageSpec {
    /// Generated figures ([`crate::pipeline::stage::generate`]).
    Generate(GenerateSpec),
    /// Per-file mesh statistics ([`crate::pipeline::stage::scan`]).
    Scan(ScanSpec),
    /// Per-shape preprocessing artifacts ([`crate::pipeline::stage::preprocess`]).
    Preprocess(PreprocessSpec),
    /// Geodesic errors of baselines and predicted maps ([`crate::pipeline::stage::evaluate`]).
    Evaluate(EvaluateSpec),
    /// HTML, CSV and JSON report of an evaluation ([`crate::pipeline::stage::report`]).
    Report(ReportSpec),
    /// Training ([`crate::pipeline::stage::train`]).
    Train(TrainSpec),
    /// Maps of shape pairs predicted by a checkpoint ([`crate::pipeline::stage::match_pairs`]).
    Match(MatchSpec),
    /// Intermediate poses of shape pairs ([`crate::pipeline::stage::augment`]).
    Augment(AugmentSpec),
    /// ZoomOut refinement of maps of shape pairs ([`crate::pipeline::stage::refine`]).
    Refine(RefineSpec),
    /// One benchmark record per run, compared with the earlier ones
    /// ([`crate::pipeline::stage::history`]).
    History(HistorySpec),
    /// Keypoint files derived from template correspondences ([`crate::pipeline::stage::keypoints`]).
    Keypoints(KeypointsSpec),
}

impl StageSpec {
    /// Validates the parameters into a runnable stage.
    pub fn build(self) -> Result<Box<dyn Stage>, PipelineError> {
        Ok(match self {
            Self::Generate(s) => Box::new(s.build()?),
            Self::Scan(s) => Box::new(s.build()?),
            Self::Preprocess(s) => Box::new(s.build()?),
            Self::Evaluate(s) => Box::new(s.build()?),
            Self::Report(s) => Box::new(s.build()?),
            Self::Train(s) => Box::new(crate::pipeline::stage::train::build(s)?),
            Self::Match(s) => Box::new(s.build()?),
            Self::Augment(s) => Box::new(s.build()?),
            Self::Refine(s) => Box::new(s.build()?),
            Self::History(s) => Box::new(s.build()?),
            Self::Keypoints(s) => Box::new(s.build()?),
        })
    }
}

impl PipelineFile {
    /// Parses pipeline TOML; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, PipelineError> {
        toml::from_str(text).map_err(|e| {
            let start = e.span().map(|s| s.start);
            let start = start.map(|at| refine_unknown_field(text, at, e.message()).unwrap_or(at));
            let (line, column) = start.map_or((0, 0), |at| line_column(text, at));
            PipelineError::Toml {
                path: path.to_path_buf(),
                line,
                column,
                message: e.message().trim().replace('\n', " "),
            }
        })
    }
}

impl PipelineFile {
    /// Parses pipeline TOML with `--set` overrides applied ([`crate::pipeline::overrides`]).
    pub fn parse_with(text: &str, path: &Path, overrides: &[Override]) -> Result<Self, PipelineError> {
        let parsed = Self::parse(text, path)?;
        if overrides.is_empty() {
            return Ok(parsed);
        }
        let toml_error =
            |message: String| PipelineError::Toml { path: path.to_path_buf(), line: 0, column: 0, message };
        let mut doc: toml::Table = toml::from_str(text).map_err(|e| toml_error(e.message().to_string()))?;
        crate::pipeline::overrides::apply(&mut doc, overrides).map_err(toml_error)?;
        Self::deserialize(toml::Value::Table(doc)).map_err(|e| {
            let given: Vec<&str> = overrides.iter().map(|o| o.raw.as_str()).collect();
            toml_error(format!("after --set {}: {}", given.join(", --set "), e.message().trim().replace('\n', " ")))
        })
    }
}

/// Errors inside a `[[stage]]` table point at the table (serde buffers tagged enums); for an
/// unknown key, point at the key itself: its first occurrence after `at`, before the next table.
fn refine_unknown_field(text: &str, at: usize, message: &str) -> Option<usize> {
    let key = message.strip_prefix("unknown field `")?.split('`').next()?;
    let mut offset = at;
    for (i, line) in text.get(at..)?.split_inclusive('\n').enumerate() {
        let trimmed = line.trim_start();
        if i > 0 && trimmed.starts_with('[') {
            return None;
        }
        if let Some(rest) = trimmed.strip_prefix(key) {
            if rest.trim_start().starts_with('=') {
                return Some(offset + (line.len() - trimmed.len()));
            }
        }
        offset += line.len();
    }
    None
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = text.get(..at).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}
