//! Where a path written in a pipeline file points. Two bases, as in DVC's `dvc.yaml`:
//!
//! - a relative path that names a stage output of the pipeline (or lies inside one, or inside the
//!   run's state folder `.neuromorph`) is in the **run folder** (`run --out`, or the file's `out`);
//! - every other relative path — the data a pipeline reads — is relative to the **folder of the
//!   pipeline file**, so the same file runs from any working directory and with any `--out`.
//!
//! Absolute paths are taken as they are. Paths are joined lexically (`a/b` + `../c` → `a/c`), so
//! a run folder that does not exist yet (a dry run's) still resolves.

use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use crate::pipeline::plan::{overlaps, STATE_DIR};

/// The two bases of a run and the declared outputs that select the run folder.
#[derive(Debug, Clone)]
pub struct PathBase {
    run_dir: PathBuf,
    file_dir: PathBuf,
    run_paths: Arc<[PathBuf]>,
}

impl PathBase {
    /// Bases of a run in `run_dir` of a pipeline file in `file_dir`, whose stages declare the
    /// outputs `run_paths`.
    pub fn new(run_dir: &Path, file_dir: &Path, run_paths: Vec<PathBuf>) -> Self {
        let mut run_paths = run_paths;
        run_paths.push(PathBuf::from(STATE_DIR));
        Self { run_dir: run_dir.to_path_buf(), file_dir: file_dir.to_path_buf(), run_paths: run_paths.into() }
    }

    /// Every relative path in the run folder (commands that build a one-stage plan from their
    /// arguments, whose paths are absolute already).
    pub fn run_folder_only(run_dir: &Path) -> Self {
        Self { run_dir: run_dir.to_path_buf(), file_dir: run_dir.to_path_buf(), run_paths: Arc::from([]) }
    }

    /// The run folder.
    pub fn run_dir(&self) -> &Path {
        &self.run_dir
    }

    /// The folder of the pipeline file.
    pub fn file_dir(&self) -> &Path {
        &self.file_dir
    }

    /// True when relative `declared` is (inside) a stage output or the state folder.
    pub fn is_run_path(&self, declared: &Path) -> bool {
        self.run_paths.iter().any(|o| overlaps(o, declared))
    }

    /// The file or folder `declared` names.
    pub fn resolve(&self, declared: &Path) -> PathBuf {
        if declared.is_absolute() {
            declared.to_path_buf()
        } else if self.run_paths.is_empty() || self.is_run_path(declared) {
            join_lexically(&self.run_dir, declared)
        } else {
            join_lexically(&self.file_dir, declared)
        }
    }
}

/// `base` joined with `rel`, `..` folded into `base` lexically (`out/a` + `../b/c` → `out/b/c`);
/// `.` when nothing is left.
pub fn join_lexically(base: &Path, rel: &Path) -> PathBuf {
    if rel.is_absolute() {
        return rel.to_path_buf();
    }
    let mut out = PathBuf::new();
    for c in base.join(rel).components() {
        match c {
            Component::ParentDir if matches!(out.components().next_back(), Some(Component::Normal(_))) => {
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other.as_os_str()),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

/// The folder of a pipeline file (`.` for a bare file name).
pub fn file_dir(pipeline_file: &Path) -> PathBuf {
    match pipeline_file.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}
