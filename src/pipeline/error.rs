//! Errors of the pipeline layer. Each variant names the file, stage or item it concerns; causes
//! are kept as `source` so the CLI can print the whole chain on one line.

use std::path::PathBuf;

/// A cause from code below the pipeline (mesh IO, generator, a later stage's model code).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Everything that can stop a pipeline, a stage or an item.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The operating system refused to read or write a file.
    #[error("{}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The pipeline file is not valid TOML or does not match the schema.
    #[error("{}:{line}:{column}: {message}", path.display())]
    Toml {
        /// The pipeline file.
        path: PathBuf,
        /// 1-based line of the offending key or value (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// The pipeline parses but cannot be run as written.
    #[error("{}: {message}", path.display())]
    InvalidPipeline {
        /// The pipeline file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A stage's parameters are invalid (checked when the plan is built).
    #[error("stage `{stage}`: {message}")]
    InvalidStage {
        /// Stage name.
        stage: String,
        /// What is wrong.
        message: String,
    },
    /// A declared input does not exist.
    #[error("stage `{stage}`: input {} does not exist", path.display())]
    MissingInput {
        /// Stage name.
        stage: String,
        /// The input, as declared.
        path: PathBuf,
    },
    /// A stage finished without producing a declared output.
    #[error("stage `{stage}`: declared output {} was not produced", path.display())]
    MissingOutput {
        /// Stage name.
        stage: String,
        /// The output, as declared.
        path: PathBuf,
    },
    /// `--only` names no stage of the pipeline.
    #[error("no stage named `{name}` (stages: {available})")]
    UnknownStage {
        /// The requested name.
        name: String,
        /// The stage names, comma-separated.
        available: String,
    },
    /// A stage failed as a whole.
    #[error("stage `{stage}`")]
    Stage {
        /// Stage name.
        stage: String,
        /// Why.
        #[source]
        source: BoxError,
    },
    /// One item (a shape, a pair) of a stage failed.
    #[error("stage `{stage}`, item `{item}`")]
    Item {
        /// Stage name.
        stage: String,
        /// Item id.
        item: String,
        /// Why.
        #[source]
        source: BoxError,
    },
    /// Another live process writes the run folder (its OS lock is held).
    #[error("{}: in use: {what} (held by {holders}); wait for it or stop it", run_dir.display())]
    Busy {
        /// The run folder.
        run_dir: PathBuf,
        /// What holds it, as seen by this run.
        what: String,
        /// The holders' pid, host, shard and start time, `; `-separated.
        holders: String,
    },
    /// The run folder cannot be written (read-only file system, no permission): found before
    /// any stage runs.
    #[error("run folder {} is not writable", run_dir.display())]
    NotWritable {
        /// The run folder.
        run_dir: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Ctrl-C stopped the run: the stage in progress kept what it finished (a checkpoint, its
    /// item ledger), and the same command continues from there.
    #[error("interrupted during stage `{stage}`: finished work is kept; run the same command again to continue")]
    Interrupted {
        /// The stage that was running.
        stage: String,
    },
    /// The scan could not start.
    #[error(transparent)]
    Scan(#[from] crate::pipeline::scan::ScanError),
}

impl PipelineError {
    /// IO error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
    /// Wraps any cause as the failure of stage `stage`.
    pub fn stage(stage: &str, source: impl Into<BoxError>) -> Self {
        Self::Stage { stage: stage.to_string(), source: source.into() }
    }
}

/// The error and all its causes on one line, joined by `: ` (for manifests and summaries).
pub fn error_chain(err: &(dyn std::error::Error + 'static)) -> String {
    let mut out = err.to_string();
    let mut cur = err.source();
    while let Some(e) = cur {
        let s = e.to_string();
        // Transparent wrappers repeat their cause's message; print it once.
        if !out.ends_with(&s) {
            out.push_str(": ");
            out.push_str(&s);
        }
        cur = e.source();
    }
    out.replace(['\n', '\r'], " ")
}
