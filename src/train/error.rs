//! Errors of training and checkpoints.

use std::path::PathBuf;

/// What went wrong while building a data set, training, or reading/writing a checkpoint.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The network or a loss failed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A loss function rejected its inputs.
    #[error(transparent)]
    Loss(#[from] crate::model::loss::LossError),
    /// A tensor operation failed.
    #[error("tensor operation failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// The training configuration is invalid.
    #[error("invalid training config: {0}")]
    Config(String),
    /// The data set cannot be built (empty, inconsistent shapes).
    #[error("data set: {0}")]
    Dataset(String),
    /// A shape, its ground truth or a frame of the data set could not be read, prepared or
    /// written; `context` (possibly empty) says which.
    #[error("data set: {}", with_context(context, source))]
    DatasetCause {
        /// The shape or file, and the step.
        context: String,
        /// Why.
        #[source]
        source: BoxError,
    },
    /// A checkpoint file is unusable.
    #[error("checkpoint {path}: {message}")]
    Checkpoint {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A non-finite loss (the run would only produce NaN weights from here).
    #[error("non-finite loss {value} at epoch {epoch}, pair {pair} ({x} → {y})")]
    NonFinite {
        /// The loss value.
        value: f64,
        /// Epoch of the pair.
        epoch: u64,
        /// Pair index in the data set.
        pair: usize,
        /// Source shape name.
        x: String,
        /// Target shape name.
        y: String,
    },
    /// Writing the training log failed.
    #[error("training log {path}: {message}")]
    Log {
        /// The log file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// A cause from the layers below training (mesh IO, preprocessing, inference).
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

fn with_context(context: &str, source: &BoxError) -> String {
    if context.is_empty() {
        source.to_string()
    } else {
        format!("{context}: {source}")
    }
}

impl TrainError {
    /// The data set failed at `context` (a shape or file and the step; may be empty) because of
    /// `source`.
    pub(crate) fn dataset(context: impl Into<String>, source: impl Into<BoxError>) -> Self {
        Self::DatasetCause { context: context.into(), source: source.into() }
    }
    /// The same error with `prefix` (a file) before its data-set context.
    pub(crate) fn in_file(self, prefix: &std::path::Path) -> Self {
        match self {
            Self::Dataset(m) => Self::Dataset(format!("{}: {m}", prefix.display())),
            Self::DatasetCause { context, source } => {
                let context = if context.is_empty() {
                    prefix.display().to_string()
                } else {
                    format!("{}: {context}", prefix.display())
                };
                Self::DatasetCause { context, source }
            }
            e => e,
        }
    }
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }
    pub(crate) fn ckpt(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Checkpoint { path: path.into(), message: message.into() }
    }
}

/// Result of the training layer.
pub type Result<T> = std::result::Result<T, TrainError>;
