//! A pipeline resolved once, up front, into validated stages: unique names, outputs inside the
//! run folder and disjoint, and every input produced by an earlier stage (never a later one).

use std::path::{Component, Path, PathBuf};

use crate::pipeline::hash::is_inside_relative;
use crate::pipeline::spec::PipelineFile;
use crate::pipeline::stage::Stage;
use crate::pipeline::PipelineError;

/// Folder of the run folder reserved for the item ledgers.
pub const STATE_DIR: &str = ".neuromorph";

/// A validated pipeline.
#[derive(Debug)]
pub struct Plan {
    /// The pipeline file it came from.
    pub path: PathBuf,
    /// Pipeline name.
    pub name: String,
    /// The pipeline seed.
    pub seed: u64,
    /// Default run folder from the file, if any, resolved against the file's folder.
    pub out: Option<PathBuf>,
    /// The folder of the pipeline file: relative data paths are resolved against it.
    pub file_dir: PathBuf,
    /// Stages in run order.
    pub stages: Vec<Box<dyn Stage>>,
}

impl Plan {
    /// Reads, parses and validates a pipeline file.
    pub fn load(path: &Path) -> Result<Self, PipelineError> {
        Self::load_with(path, &[])
    }

    /// Reads a pipeline file with `--set` overrides applied, parses and validates it.
    pub fn load_with(path: &Path, overrides: &[crate::pipeline::overrides::Override]) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|e| PipelineError::io(path, e))?;
        Self::from_file(PipelineFile::parse_with(&text, path, overrides)?, path)
    }

    /// Validates a parsed pipeline file.
    pub fn from_file(file: PipelineFile, path: &Path) -> Result<Self, PipelineError> {
        let invalid = |message: String| PipelineError::InvalidPipeline { path: path.to_path_buf(), message };
        if file.stages.is_empty() {
            return Err(invalid("no [[stage]] defined".into()));
        }
        let stages = file.stages.into_iter().map(|s| s.build()).collect::<Result<Vec<_>, _>>()?;
        for (i, s) in stages.iter().enumerate() {
            let name = s.name();
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                return Err(invalid(format!("stage name {name:?} must be non-empty letters, digits, `_` or `-`")));
            }
            if stages[..i].iter().any(|o| o.name() == name) {
                return Err(invalid(format!("two stages are named `{name}`; give one a `name = ...`")));
            }
        }
        for (i, s) in stages.iter().enumerate() {
            let name = s.name();
            for out in s.outputs() {
                if !is_inside_relative(&out) {
                    return Err(invalid(format!(
                        "stage `{name}`: output {out:?} must be relative, inside the run folder"
                    )));
                }
                let first = out.components().find(|c| !matches!(c, Component::CurDir));
                let first = first.map(|c| c.as_os_str().to_string_lossy().into_owned()).unwrap_or_default();
                if first == STATE_DIR || first.starts_with("manifest") {
                    return Err(invalid(format!("stage `{name}`: output {out:?} is reserved for the run's records")));
                }
                for (j, other) in stages.iter().enumerate() {
                    if other.outputs().iter().any(|o| (j != i || o != &out) && overlaps(o, &out)) {
                        return Err(invalid(format!(
                            "stage `{name}`: output {out:?} overlaps an output of stage `{}`",
                            other.name()
                        )));
                    }
                }
            }
            for input in s.inputs() {
                if input.is_absolute() {
                    continue;
                }
                if let Some(later) = stages[i..].iter().find(|o| o.outputs().iter().any(|out| overlaps(out, &input))) {
                    return Err(invalid(format!(
                        "stage `{name}` reads {input:?}, which stage `{}` writes; a stage may only read earlier stages' outputs",
                        later.name()
                    )));
                }
            }
        }
        let file_dir = crate::pipeline::paths::file_dir(path);
        Ok(Self {
            path: path.to_path_buf(),
            name: file.pipeline.name,
            seed: file.pipeline.seed,
            out: file.pipeline.out.map(|o| crate::pipeline::paths::join_lexically(&file_dir, &o)),
            file_dir,
            stages,
        })
    }

    /// How the paths of a run of this plan in `run_dir` resolve.
    pub fn path_base(&self, run_dir: &Path) -> crate::pipeline::paths::PathBase {
        let outputs = self.stages.iter().flat_map(|s| s.outputs()).collect();
        crate::pipeline::paths::PathBase::new(run_dir, &self.file_dir, outputs)
    }

    /// The stage named `name`.
    pub fn stage(&self, name: &str) -> Result<&dyn Stage, PipelineError> {
        self.stages.iter().find(|s| s.name() == name).map(|s| s.as_ref()).ok_or_else(|| PipelineError::UnknownStage {
            name: name.to_string(),
            available: self.stages.iter().map(|s| s.name()).collect::<Vec<_>>().join(", "),
        })
    }
}

/// True when one path equals or contains the other (component-wise).
pub fn overlaps(a: &Path, b: &Path) -> bool {
    let norm = |p: &Path| -> Vec<String> {
        p.components()
            .filter(|c| !matches!(c, Component::CurDir))
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect()
    };
    let (a, b) = (norm(a), norm(b));
    let n = a.len().min(b.len());
    a[..n] == b[..n]
}
