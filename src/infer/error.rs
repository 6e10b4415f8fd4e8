//! Errors of inference.

use std::path::PathBuf;

/// What went wrong while preparing shapes or predicting.
#[derive(Debug, thiserror::Error)]
pub enum InferError {
    /// The network failed.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A tensor operation failed.
    #[error("tensor operation failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// Decimation of an input mesh failed.
    #[error("{name}: decimation: {source}")]
    Decimate {
        /// The shape.
        name: String,
        /// Why.
        source: crate::geometry::DecimateError,
    },
    /// An input mesh is unusable.
    #[error("{name}: {source}")]
    Mesh {
        /// The shape.
        name: String,
        /// Why.
        source: crate::mesh::MeshError,
    },
    /// Inputs that do not fit together.
    #[error("{0}")]
    Input(String),
    /// Writing an output failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Result of inference.
pub type Result<T> = std::result::Result<T, InferError>;
